//! Whether a simulation of N disks fits in the memory this process may use, asked before
//! the work: past it the kernel kills the process (exit 134 or 137) with nothing said.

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
    [meminfo, cgroup].into_iter().flatten().min()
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
}
