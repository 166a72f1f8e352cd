//! Facts about this process and machine recorded in manifests and leases.

/// The host name (or "unknown").
pub fn host() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes into buf.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return "unknown".into();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

/// What makes a process id meaningful: this boot of this kernel and this PID namespace
/// ("<boot id>/pid:[<inode>]"; empty where /proc does not tell). Two processes whose
/// machine ids agree can ask each other's pids; on a shared store, others cannot.
pub fn machine_id() -> String {
    let boot = std::fs::read_to_string("/proc/sys/kernel/random/boot_id").unwrap_or_default();
    let ns = std::fs::read_link("/proc/self/ns/pid").unwrap_or_default();
    if boot.trim().is_empty() || ns.as_os_str().is_empty() {
        return String::new();
    }
    format!("{}/{}", boot.trim(), ns.display())
}

/// Whether a process with this id runs on this host.
pub fn process_alive(pid: u32) -> bool {
    // 0 and ids beyond pid_t would make kill() address a process group or every process.
    if pid == 0 || pid > i32::MAX as u32 {
        return false;
    }
    // SAFETY: signal 0 only checks for existence and permission.
    let rc = unsafe { libc::kill(pid as libc::pid_t, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// CPU seconds (user + system) used by this process so far, all threads.
pub fn cpu_seconds() -> f64 {
    // SAFETY: getrusage fills the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } != 0 {
        return 0.0;
    }
    let t = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

/// The current UTC time as RFC 3339, to the second.
pub fn now_rfc3339() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    rfc3339(secs)
}

/// Seconds since 1970 as RFC 3339 UTC (days to civil date after Howard Hinnant's method).
fn rfc3339(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The git commit jampipe was built from ("unknown" outside a git checkout).
pub fn git_commit() -> &'static str {
    option_env!("JAMPIPE_GIT_COMMIT").unwrap_or("unknown")
}

static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The first stopping signal received (0: none).
static STOP_SIGNAL: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    // Only the first signal is recorded: it decides the exit code.
    let _ = STOP_SIGNAL.compare_exchange(
        0,
        signal,
        std::sync::atomic::Ordering::SeqCst,
        std::sync::atomic::Ordering::SeqCst,
    );
    if STOP.swap(true, std::sync::atomic::Ordering::SeqCst) {
        // A second signal: the user does not want to wait for the checkpoint.
        // SAFETY: _exit is async-signal-safe.
        unsafe { libc::_exit(130) };
    }
}

/// The exit code of a run stopped by a signal, by the shell's convention 128 + signal:
/// 130 after SIGINT (Ctrl-C), 143 after SIGTERM, and 143 after SIGUSR1 too (Slurm's
/// warning before the TERM of a time limit, so a batch script sees one code for both).
pub fn stopped_exit_code() -> i32 {
    match STOP_SIGNAL.load(std::sync::atomic::Ordering::SeqCst) {
        libc::SIGINT => 130,
        _ => 143,
    }
}

/// A flag set by SIGINT, SIGTERM or SIGUSR1 (the warning Slurm sends before a time limit
/// when asked with --signal): long work checks it, saves a checkpoint and stops. A second
/// signal exits at once.
pub fn stop_on_signals() -> &'static std::sync::atomic::AtomicBool {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only touches an atomic and calls _exit.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
        libc::signal(libc::SIGUSR1, handler);
    }
    &STOP
}

#[cfg(test)]
mod tests {
    #[test]
    fn civil_dates() {
        assert_eq!(super::rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(super::rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(super::rfc3339(1_797_120_000 + 3661), "2026-12-13T01:01:01Z");
    }
}
