//! Thread blocks: how per-particle work is cut into contiguous, chunk-aligned blocks (one per
//! thread), the balance that moves the cuts toward equal block times, and the helpers that
//! keep a threaded step's workers awake. The force loop, the list build and the integrator
//! all cut their work this way; see [`crate::forces`] for why the cuts never change the bits.

use std::sync::atomic::{AtomicBool, Ordering};

/// Rows per reduction chunk; fixed so that sums do not depend on the thread count. Blocks
/// start at multiples of it.
pub const CHUNK: usize = 256;
/// Below this N the loop runs on the calling thread (same bits, no scheduling overhead).
pub const PARALLEL_MIN_PARTICLES: usize = 4096;

/// Evaluations between moves of the block bounds.
const BALANCE_EVERY: u32 = 20;

/// The threaded loop's block bounds, moved a chunk at a time toward equal block times (as
/// LAMMPS's `fix balance` moves its cuts). The bits do not depend on where the chunk-aligned
/// cuts fall, so the bounds are free to follow the machine's timing; what they correct is the
/// extra work of every block after the first (its cross pairs), about 8 % of a block at
/// N = 64000 on 2 threads.
#[derive(Clone, Debug, Default)]
pub struct Balance {
    bounds: Vec<usize>,
    /// Seconds per block since the last move.
    seconds: Vec<f64>,
    evaluations: u32,
}

impl Balance {
    /// The bounds for `blocks` blocks of `n` particles (even ones for a new layout).
    pub(crate) fn bounds(&mut self, n: usize, blocks: usize) -> Vec<usize> {
        let even = block_bounds(n, blocks);
        if self.bounds.len() != even.len() || self.bounds.last() != even.last() {
            self.seconds = vec![0.0; even.len() - 1];
            self.evaluations = 0;
            self.bounds = even;
        }
        self.bounds.clone()
    }

    /// Add one evaluation's block finish times (seconds from the start of the parallel
    /// region to each block's end, so that a block that started late, its worker descheduled
    /// by another process, counts as slow). Every [`BALANCE_EVERY`] evaluations each block's
    /// share moves half-way toward its measured speed (chunks per second): a core shared with
    /// another process gets the work it can do, in a few moves rather than a chunk at a time.
    pub(crate) fn record(&mut self, seconds: &[f64]) {
        for (a, s) in self.seconds.iter_mut().zip(seconds) {
            *a += s;
        }
        self.evaluations += 1;
        if self.evaluations < BALANCE_EVERY {
            return;
        }
        let b = &mut self.bounds;
        let n = *b.last().expect("bounds");
        let blocks = b.len() - 1;
        let total = n.div_ceil(CHUNK);
        // Chunks per block (the last may be short of a whole chunk) and their speeds.
        let size: Vec<f64> = (0..blocks).map(|k| (b[k + 1] - b[k]) as f64 / CHUNK as f64).collect();
        let speed: Vec<f64> =
            (0..blocks).map(|k| size[k] / self.seconds[k].max(f64::MIN_POSITIVE)).collect();
        let sum: f64 = speed.iter().sum();
        if sum.is_finite() && sum > 0.0 {
            let mut cut = 0.0;
            for k in 1..blocks {
                let target = total as f64 * speed[k - 1] / sum;
                cut += size[k - 1] + 0.5 * (target - size[k - 1]);
                // Each block keeps at least one chunk; cuts stay ascending.
                let lo = b[k - 1] / CHUNK + 1;
                let hi = total - (blocks - k);
                let c = (cut.round() as usize).clamp(lo, hi.max(lo));
                b[k] = (c * CHUNK).min(n);
                cut = (b[k] / CHUNK) as f64;
            }
        }
        self.seconds.iter_mut().for_each(|s| *s = 0.0);
        self.evaluations = 0;
    }
}

/// How many blocks per-particle work is cut into: one per thread from
/// [`PARALLEL_MIN_PARTICLES`] on, else one.
pub fn parallel_blocks(n: usize) -> usize {
    if n >= PARALLEL_MIN_PARTICLES {
        rayon::current_num_threads()
    } else {
        1
    }
}

/// Wait-loop turns a kept-awake worker spins on the CPU before it starts yielding it to the
/// OS between checks (about 10 to 50 microseconds, longer than the serial gaps of a step at
/// the sizes that thread). With another process on the machine a pure spin took the core
/// from it: 2 threads ran 2.2x slower than 1 beside one busy process.
const SPINS_BEFORE_YIELD: u32 = 1 << 12;

/// The cores this process may run on: its CPU affinity and cgroup quota (what
/// `available_parallelism` reads), and no more than `SLURM_CPUS_PER_TASK` inside a Slurm job
/// (whose task plugin need not bind the process). What `run.threads = 0` means.
pub fn usable_cores() -> usize {
    let os = std::thread::available_parallelism().map_or(1, |n| n.get());
    let slurm = std::env::var("SLURM_CPUS_PER_TASK").ok().and_then(|v| v.trim().parse().ok());
    slurm.filter(|&c: &usize| c >= 1).map_or(os, |c| c.min(os))
}

/// Run `f` with the thread pool's other workers kept awake: each spins, running whatever
/// jobs are pending, until `f` returns (after [`SPINS_BEFORE_YIELD`] idle turns it yields the
/// core to the OS at each turn, so that a busy machine's other processes are not starved). A threaded step has three parallel regions a few
/// milliseconds apart, and idle rayon workers fall asleep between them; on a virtual machine
/// a sleeping worker can take over a millisecond to wake, and its block then runs after the
/// caller's instead of beside it (measured at N = 64000 on 2 threads: in 3 to 10 of 31
/// force evaluations). The cost is that the other cores spin through the serial parts of a
/// step, as an OpenMP runtime with an active wait policy does. For `n` particles below the
/// parallel threshold (one block) it just runs `f`.
pub fn with_workers_awake<R: Send>(n: usize, f: impl FnOnce() -> R + Send) -> R {
    let others = rayon::current_num_threads().saturating_sub(1);
    if parallel_blocks(n) < 2 || others == 0 || rayon::current_thread_index().is_none() {
        return f();
    }
    let done = AtomicBool::new(false);
    /// Releases the spinning workers however `f` ends (a panic included).
    struct Release<'a>(&'a AtomicBool);
    impl Drop for Release<'_> {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Release);
        }
    }
    let caller = rayon::current_thread_index();
    rayon::scope(|scope| {
        for _ in 0..others {
            scope.spawn(|_| {
                // The caller may pick a spinner up itself while it waits inside `f`; spinning
                // there would wait for `f`'s end forever.
                if rayon::current_thread_index() == caller {
                    return;
                }
                let mut idle = 0u32;
                while !done.load(Ordering::Acquire) {
                    if rayon::yield_now() == Some(rayon::Yield::Executed) {
                        idle = 0;
                    } else if idle < SPINS_BEFORE_YIELD {
                        idle += 1;
                        std::hint::spin_loop();
                    } else {
                        std::thread::yield_now();
                    }
                }
            });
        }
        let _release = Release(&done);
        f()
    })
}

/// The first particle of each of (at most) `blocks` blocks, and N: multiples of CHUNK, as
/// even as that allows.
pub fn block_bounds(n: usize, blocks: usize) -> Vec<usize> {
    let chunks = n.div_ceil(CHUNK).max(1);
    let blocks = blocks.clamp(1, chunks);
    (0..=blocks).map(|b| (b * chunks / blocks * CHUNK).min(n)).collect()
}

/// Split `buf` at the given cut points (ascending, the first 0 and the last the length).
pub fn split_at<T>(mut buf: &mut [T], cuts: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    let mut first = 0usize;
    for end in cuts.skip(1) {
        let (a, b) = buf.split_at_mut(end - first);
        out.push(a);
        buf = b;
        first = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Finish times of blocks `bounds` when block k processes a chunk in `per_chunk[k]`
    /// seconds and starts `late[k]` seconds after the region.
    fn finish(bounds: &[usize], per_chunk: &[f64], late: &[f64]) -> Vec<f64> {
        (0..bounds.len() - 1)
            .map(|k| late[k] + (bounds[k + 1] - bounds[k]) as f64 / CHUNK as f64 * per_chunk[k])
            .collect()
    }

    #[test]
    fn the_balance_gives_a_shared_core_the_work_it_can_do() {
        // 64 chunks on 2 blocks; the second block's core does a chunk in 3x the time (another
        // process has two thirds of it): equal finish times need a 3:1 split, 48 | 16 chunks.
        let n = 64 * CHUNK;
        let mut b = Balance::default();
        let mut bounds = b.bounds(n, 2);
        assert_eq!(bounds, vec![0, 32 * CHUNK, n]);
        for _ in 0..10 * BALANCE_EVERY {
            b.record(&finish(&bounds, &[1.0, 3.0], &[0.0, 0.0]));
            bounds = b.bounds(n, 2);
        }
        assert_eq!(bounds[1], 48 * CHUNK, "{bounds:?}");
        // A block that starts late counts as slow: its worker was descheduled.
        let mut b = Balance::default();
        let mut bounds = b.bounds(n, 2);
        for _ in 0..10 * BALANCE_EVERY {
            b.record(&finish(&bounds, &[1.0, 1.0], &[0.0, 16.0]));
            bounds = b.bounds(n, 2);
        }
        // (Equal finish times at 40 | 24; the speed model settles within a chunk of it.)
        assert!((39..=40).contains(&(bounds[1] / CHUNK)), "{bounds:?}");
        // Equal cores keep the even split, and every block keeps at least one chunk.
        let mut b = Balance::default();
        let mut bounds = b.bounds(n, 4);
        for _ in 0..10 * BALANCE_EVERY {
            b.record(&finish(&bounds, &[1.0, 1.0, 1.0, 1e6], &[0.0; 4]));
            bounds = b.bounds(n, 4);
        }
        assert!(bounds.windows(2).all(|w| w[1] - w[0] >= CHUNK), "{bounds:?}");
        assert_eq!(bounds[4] - bounds[3], CHUNK, "{bounds:?}");
    }
}
