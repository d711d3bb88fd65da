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

    /// Add one evaluation's block times; every [`BALANCE_EVERY`] evaluations move each cut by
    /// a chunk toward the slower neighbour when the two differ by more than a chunk's time.
    pub(crate) fn record(&mut self, seconds: &[f64]) {
        for (a, s) in self.seconds.iter_mut().zip(seconds) {
            *a += s;
        }
        self.evaluations += 1;
        if self.evaluations < BALANCE_EVERY {
            return;
        }
        let b = &mut self.bounds;
        for c in 1..b.len() - 1 {
            let (left, right) = (self.seconds[c - 1], self.seconds[c]);
            let chunks = |k: usize| ((b[k + 1] - b[k]) / CHUNK).max(1) as f64;
            if left - right > left / chunks(c - 1) && b[c] - b[c - 1] > CHUNK {
                b[c] -= CHUNK;
            } else if right - left > right / chunks(c) && b[c + 1] - b[c] > CHUNK {
                b[c] += CHUNK;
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

/// Run `f` with the thread pool's other workers kept awake: each spins, running whatever
/// jobs are pending, until `f` returns. A threaded step has three parallel regions a few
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
                while !done.load(Ordering::Acquire) {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::hint::spin_loop();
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
