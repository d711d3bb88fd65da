//! Thread blocks: how per-particle work is cut into contiguous, chunk-aligned blocks (one per
//! thread), the balance that moves the cuts toward equal block times, and the helpers that
//! keep a threaded step's workers awake, and the governor that runs a shear run's stretches
//! threaded or on one thread, whichever the machine's load makes faster (docs/performance.md
//! §3). The force loop, the list build and the integrator all cut their work this way; see
//! [`crate::forces`] for why the cuts never change the bits.

use std::cell::Cell;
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
        // One block (a serial stretch) keeps what the threaded cuts have learnt.
        if blocks < 2 {
            return even;
        }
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

thread_local! {
    /// Set while [`serially`] runs on this thread: its loops take one block.
    static SERIAL: Cell<bool> = const { Cell::new(false) };
}

/// How many blocks per-particle work is cut into: one per thread from
/// [`PARALLEL_MIN_PARTICLES`] on (outside [`serially`]), else one.
pub fn parallel_blocks(n: usize) -> usize {
    if n >= PARALLEL_MIN_PARTICLES && !SERIAL.with(Cell::get) {
        rayon::current_num_threads()
    } else {
        1
    }
}

/// Run `f` with every loop it cuts into blocks on this thread in one block, on this thread.
/// The bits are those of any other cut (see [`crate::forces`]); only the time differs.
pub fn serially<R>(f: impl FnOnce() -> R) -> R {
    /// Restores the caller's setting however `f` ends.
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            SERIAL.with(|s| s.set(self.0));
        }
    }
    let _restore = Restore(SERIAL.with(|s| s.replace(true)));
    f()
}

/// Steps of each probe: the threaded way, then the serial one, back to back.
const PROBE_STEPS: u64 = 48;
/// Steps run the chosen way after a probe that changed the choice; each probe that confirms
/// it doubles the stretch, up to [`MAX_RUN_STEPS`], so that a steady machine pays little for
/// the probes (a threaded probe beside a busy core costs about its own length again).
const RUN_STEPS: u64 = 2048;
const MAX_RUN_STEPS: u64 = 32 * RUN_STEPS;

/// Whether a long loop of steps runs its blocks on the thread pool or all on the calling
/// thread, chosen from the machine's timing: between stretches of the chosen way it runs
/// [`PROBE_STEPS`] steps each way and keeps the way whose mean step was faster. On a free
/// machine that is the pool; beside another process that holds a core, the pool's barriers
/// (three regions a step) wait for a worker the OS has descheduled for a time slice, and one
/// thread is faster (measured in docs/performance.md §3). The mean, not the median: a
/// descheduled worker makes the threaded step times bimodal, and throughput is the mean.
/// Steps that rebuilt the neighbour list are left out of it (they fall unevenly into
/// the two probes). The cut does not change the bits, so neither does the choice. The
/// threaded probe comes first, so a short run (tests, a bench of a few steps) is threaded as
/// before.
#[derive(Clone, Debug)]
pub struct Governor {
    stage: Stage,
    /// Steps left in the stage.
    left: u64,
    /// The way chosen by the last probe.
    threaded: bool,
    /// Steps of the next stretch the chosen way.
    run_steps: u64,
    /// Sum and count of the current probe's counted step times (seconds).
    sum: f64,
    count: u32,
    /// The threaded probe's mean step time.
    threaded_mean: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Stage {
    ProbeThreaded,
    ProbeSerial,
    Run,
    /// One way for good, no probes ([`Governor::pinned`]).
    Pinned,
}

impl Default for Governor {
    fn default() -> Self {
        Self {
            stage: Stage::ProbeThreaded,
            left: PROBE_STEPS,
            threaded: true,
            run_steps: RUN_STEPS,
            sum: 0.0,
            count: 0,
            threaded_mean: 0.0,
        }
    }
}

impl Governor {
    /// A governor that runs every step one way and never probes: for `bench`, which times
    /// the threaded way itself. Its timed stretch (936 steps at N = 64000) holds one probe of
    /// 96 steps, and a threaded probe that met a descheduled worker left the whole stretch
    /// serial (1.01x once in four invocations here, beside a two-copy ceiling of 1.93x;
    /// docs/performance.md, session 36).
    pub fn pinned(threaded: bool) -> Self {
        Self { stage: Stage::Pinned, left: u64::MAX, threaded, ..Self::default() }
    }

    /// How the next steps run (threaded or not), and how many of them at most.
    pub fn next(&self) -> (bool, u64) {
        let threaded = match self.stage {
            Stage::ProbeThreaded => true,
            Stage::ProbeSerial => false,
            Stage::Run | Stage::Pinned => self.threaded,
        };
        (threaded, self.left)
    }

    /// One step run the way [`Governor::next`] said: its wall time, and whether it rebuilt
    /// the neighbour list.
    pub fn step(&mut self, seconds: f64, rebuilt: bool) {
        if self.stage == Stage::Pinned {
            return;
        }
        if self.stage != Stage::Run && !rebuilt {
            self.sum += seconds;
            self.count += 1;
        }
        self.left = self.left.saturating_sub(1);
        if self.left > 0 {
            return;
        }
        // A probe with no counted step (every step rebuilt) says nothing: keep the choice.
        let mean = if self.count > 0 { self.sum / self.count as f64 } else { f64::NAN };
        (self.sum, self.count) = (0.0, 0);
        (self.stage, self.left) = match self.stage {
            Stage::ProbeThreaded => {
                self.threaded_mean = mean;
                (Stage::ProbeSerial, PROBE_STEPS)
            }
            Stage::ProbeSerial => {
                let threaded = if mean.is_nan() || self.threaded_mean.is_nan() {
                    self.threaded
                } else {
                    !(mean < self.threaded_mean)
                };
                self.run_steps = if threaded == self.threaded {
                    (2 * self.run_steps).min(MAX_RUN_STEPS)
                } else {
                    RUN_STEPS
                };
                self.threaded = threaded;
                (Stage::Run, self.run_steps)
            }
            Stage::Run => (Stage::ProbeThreaded, PROBE_STEPS),
            Stage::Pinned => unreachable!("a pinned governor returns above"),
        };
    }
}

/// Run `f` (work on `n` particles) threaded, with the pool's workers kept awake, or serially:
/// the two ways a [`Governor`] chooses between.
pub fn run_threaded<R: Send>(threaded: bool, n: usize, f: impl FnOnce() -> R + Send) -> R {
    if threaded {
        with_workers_awake(n, f)
    } else {
        serially(f)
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
        // A serial stretch (one block) in between keeps the learnt cut.
        assert_eq!(b.bounds(n, 1), vec![0, n]);
        assert_eq!(b.bounds(n, 2)[1], 48 * CHUNK);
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

    /// The ways the governor runs `steps` steps when a threaded step takes `threaded(k)`
    /// seconds and a serial one `serial(k)` (k counts the steps); every 10th step rebuilds.
    fn ways(
        g: &mut Governor,
        steps: u64,
        threaded: impl Fn(u64) -> f64,
        serial: impl Fn(u64) -> f64,
    ) -> Vec<bool> {
        (0..steps)
            .map(|k| {
                let (t, left) = g.next();
                assert!(left >= 1);
                let rebuilt = k % 10 == 9;
                let rebuild = if rebuilt { 100.0 } else { 0.0 };
                g.step(rebuild + if t { threaded(k) } else { serial(k) }, rebuilt);
                t
            })
            .collect()
    }

    #[test]
    fn the_governor_keeps_the_faster_way_and_follows_the_load() {
        let p = PROBE_STEPS as usize;
        let first = 2 * PROBE_STEPS + RUN_STEPS;
        let mut g = Governor::default();
        // A busy core: half the threaded steps wait for a descheduled worker, so their
        // median is fast and their mean slow; one thread is faster on the mean.
        let busy = |k: u64| if k.is_multiple_of(2) { 0.5 } else { 2.5 };
        let w = ways(&mut g, first, busy, |_| 1.0);
        assert!(w[..p].iter().all(|&t| t) && w[p..].iter().all(|&t| !t), "{w:?}");
        // A probe that confirms the choice doubles the next stretch.
        let w = ways(&mut g, 2 * PROBE_STEPS + 2 * RUN_STEPS, busy, |_| 1.0);
        assert!(w[2 * p..].iter().all(|&t| !t));
        assert!(g.next() == (true, PROBE_STEPS), "the stretch did not double: {:?}", g.next());
        // The load goes: the next probe hands the steps back to the pool, for RUN_STEPS.
        let w = ways(&mut g, first, |_| 0.6, |_| 1.0);
        assert!(w[..p].iter().all(|&t| t) && w[p..2 * p].iter().all(|&t| !t));
        assert!(w[2 * p..].iter().all(|&t| t));
        assert_eq!(g.next(), (true, PROBE_STEPS));
    }

    #[test]
    fn a_pinned_governor_never_probes() {
        for way in [true, false] {
            let mut g = Governor::pinned(way);
            // Whatever the timings say (the other way ten times faster), it keeps its way.
            let fast_other = |t: bool| if t == way { 10.0 } else { 1.0 };
            let w = ways(
                &mut g,
                4 * (2 * PROBE_STEPS + RUN_STEPS),
                |_| fast_other(true),
                |_| fast_other(false),
            );
            assert!(w.iter().all(|&t| t == way));
        }
    }

    #[test]
    fn serially_cuts_one_block_and_restores_the_cut() {
        let n = PARALLEL_MIN_PARTICLES;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            assert_eq!(parallel_blocks(n), 2);
            assert_eq!(serially(|| parallel_blocks(n)), 1);
            assert_eq!(parallel_blocks(n), 2);
            let r = std::panic::catch_unwind(|| serially(|| panic!("inside")));
            assert!(r.is_err());
            assert_eq!(parallel_blocks(n), 2, "a panic left the thread serial");
        });
    }
}
