//! What a run of N particles needs in memory, checked before anything is allocated: an
//! abort on a failed allocation would leave a run's lock behind (README, exit status).

use crate::error::Error;
use crate::neighbor::MAX_PARTICLES;

/// Bytes per particle of a run, generously (state, list, cells, scratch, checkpoint text).
const BYTES_PER_PARTICLE: f64 = 4096.0;

/// Refuse an `n` the index packing or this machine's free memory cannot hold, before any
/// allocation (an abort would leave a lock behind).
pub fn check_size(n: usize) -> Result<(), Error> {
    if n > MAX_PARTICLES {
        return Err(Error::Config(format!(
            "system.n = {n}: must be <= {} (the neighbour list's index width)",
            MAX_PARTICLES
        )));
    }
    let free = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        let line = m.lines().find(|l| l.starts_with("MemAvailable:"))?;
        line.split_whitespace().nth(1)?.parse::<f64>().ok().map(|kb| kb * 1024.0)
    });
    let need = n as f64 * BYTES_PER_PARTICLE;
    match free {
        Some(free) if need > free => Err(Error::Config(format!(
            "system.n = {n}: needs about {:.1} GiB, more than the {:.1} GiB free on this machine",
            need / (1u64 << 30) as f64,
            free / (1u64 << 30) as f64
        ))),
        _ => Ok(()),
    }
}
