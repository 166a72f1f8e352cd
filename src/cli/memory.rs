//! Whether a simulation of N disks fits in the memory this process may use, asked before
//! the work: past it the kernel kills the process (exit 134 or 137) with nothing said.

use crate::study::{Kind, Stage};
use crate::{Result, input_err};

/// Resident bytes per disk of a simulation (state, neighbour list, cells, forces and the
/// RKC stages' vectors), measured with `simulate --steps 2` at phi = 0.84: 296 MB at
/// N = 1e6 and 1.41 GB at N = 4e6 (352 bytes per disk), with a margin.
pub const BYTES_PER_DISK: u64 = 400;

/// The bytes this process may still take: the least of the memory the kernel calls
/// available and what the cgroup (a Slurm job's or a container's limit) leaves. None
/// where neither is known.
pub fn available() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        let line = m.lines().find(|l| l.starts_with("MemAvailable:"))?;
        let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024)
    });
    let read = |f: &str| -> Option<u64> { std::fs::read_to_string(f).ok()?.trim().parse().ok() };
    let cgroup = read("/sys/fs/cgroup/memory.max")
        .map(|max| max.saturating_sub(read("/sys/fs/cgroup/memory.current").unwrap_or(0)));
    [meminfo, cgroup, address_space_left()].into_iter().flatten().min()
}

/// What RLIMIT_AS (`ulimit -v`) leaves of this process's address space: the limit less
/// the process's virtual size now (None without a limit). A simulation past it would
/// abort on an allocation instead of saying no.
fn address_space_left() -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit only writes the struct it is given.
    if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut r) } != 0 || r.rlim_cur == libc::RLIM_INFINITY {
        return None;
    }
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmSize:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    // rlim_t is u64 here, but not on every platform.
    #[allow(clippy::unnecessary_cast)]
    let limit = r.rlim_cur as u64;
    Some(limit.saturating_sub(kb * 1024))
}

/// The bytes a stage of `s.n` disks needs (0 for the analyses, which stream their parents
/// and hold one state's summary at a time).
pub fn stage_bytes(s: &Stage) -> u64 {
    match s.kind {
        Kind::Analyze | Kind::Fit => 0,
        _ => s.n as u64 * BYTES_PER_DISK,
    }
}

/// The stage of `stages` that needs the most memory, with its bytes.
pub fn peak(stages: &[Stage]) -> Option<(&Stage, u64)> {
    stages
        .iter()
        .map(|s| (s, stage_bytes(s)))
        .max_by_key(|&(s, b)| (b, std::cmp::Reverse(s.label.clone())))
}

/// Errors (exit 2): the study's largest stage needs more than `available` bytes; the
/// message names the stage and both numbers.
pub fn check_study(stages: &[Stage], available: Option<u64>) -> Result<()> {
    let (Some((stage, need)), Some(have)) = (peak(stages), available) else {
        return Ok(());
    };
    if need <= have {
        return Ok(());
    }
    Err(input_err!(
        "stage {} ({}) needs about {:.1} GB of memory and about {:.1} GB is available here ({BYTES_PER_DISK} bytes per disk): nothing was computed; run it where the memory is, or use a smaller grid.n",
        stage.key.short(),
        stage.label,
        need as f64 / 1e9,
        have as f64 / 1e9
    ))
}

/// Errors (exit 2): N disks need more than `available` bytes, with the estimate.
pub fn check(n: usize, available: Option<u64>) -> Result<()> {
    let need = n as u64 * BYTES_PER_DISK;
    match available {
        Some(have) if need > have => Err(input_err!(
            "n = {n}: a simulation needs about {:.1} GB of memory and about {:.1} GB is available here ({BYTES_PER_DISK} bytes per disk)",
            need as f64 / 1e9,
            have as f64 / 1e9
        )),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_system_too_large_for_the_memory_is_refused_with_the_estimate() {
        assert!(check(1_000_000, Some(1_000_000_000)).is_ok());
        let e = check(100_000_000, Some(3_000_000_000)).unwrap_err().to_string();
        assert!(e.contains("40.0 GB") && e.contains("3.0 GB"), "{e}");
        assert!(check(100_000_000, None).is_ok(), "unknown memory: not refused");
        assert!(available().is_some_and(|b| b > 0), "this machine tells its memory");
    }

    #[test]
    fn a_study_whose_largest_stage_does_not_fit_is_refused_naming_it() {
        let text = "study: big\ngrid: {n: [1024, 16777216], phi: [0.84], gdot: [1.0e-4]}\nshear: {start_strain: 0.1, strain: 0.1, snapshot_every: 0.1}\n";
        let g = crate::study::Graph::expand(&crate::study::Pipeline::parse(text, "big.yaml").unwrap());
        let (stage, bytes) = peak(&g.stages).unwrap();
        assert_eq!((stage.n, bytes), (16777216, 16777216 * BYTES_PER_DISK));
        assert!(check_study(&g.stages, Some(7_000_000_000)).is_ok());
        let e = check_study(&g.stages, Some(3_000_000_000)).unwrap_err().to_string();
        assert!(
            e.contains("n=16777216") && e.contains("6.7 GB") && e.contains("3.0 GB"),
            "{e}"
        );
    }
}
