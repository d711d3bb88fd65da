//! Runtime dispatch of the hot loops to an x86-64-v3 compilation (AVX2, BMI1/2, FMA, LZCNT,
//! MOVBE) of the same source, when the CPU has it; the portable x86-64 build otherwise
//! (docs/model.md §3.8). Where the CPU has AVX-512 too, the pair loop of a law evaluated in
//! lanes (the frictional law, `lanes.rs`) takes an x86-64-v4 compilation; every other hot loop
//! stays on v3, where AVX-512 made the frictionless loop slower (docs/performance.md,
//! "AVX-512 for the laws in lanes").
//!
//! Same bits on both paths: Rust neither contracts `a * b + c` into a fused multiply-add nor
//! reassociates floating-point sums, so the wider instructions compute the same IEEE
//! operations in the same order (what the compiler gains is three-operand forms, wider lanes
//! for the element-wise loops, and BMI for the index arithmetic). The tests run both paths and
//! compare the bits; `SOFTSHEAR_ISA=baseline` in the environment forces the portable path.

use std::sync::atomic::{AtomicU8, Ordering};

/// The instruction sets the hot loops are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// The portable build (x86-64 with SSE2, or whatever the target is).
    Baseline,
    /// x86-64-v3, chosen at run time.
    V3,
    /// x86-64-v3, and x86-64-v4 (AVX-512 F, BW, CD, DQ, VL) for the loops of laws in lanes.
    V4,
}

impl Isa {
    /// The name that run summaries and `bench` record.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "Baseline",
            Isa::V3 => "V3",
            Isa::V4 => "V4",
        }
    }
}

/// The environment variable that forces the portable path (`baseline`), or asks for the
/// default (`auto`, the same as unset), for v3 (`v3`) or for v4 (`v4`; each an error where the
/// CPU lacks it).
pub const ENV: &str = "SOFTSHEAR_ISA";

/// The path [`ENV`] asks for: unset, empty or `auto`, the widest the CPU has; `baseline`;
/// `v3` or `v4`, an error where the CPU lacks it. Any other value is an error naming the
/// allowed ones (the binary checks it up front, so that a typo is not silently ignored).
pub fn requested() -> Result<Isa, String> {
    let Ok(v) = std::env::var(ENV) else { return Ok(auto()) };
    let here = || match auto() {
        Isa::V4 => "auto, baseline, v3, v4",
        Isa::V3 => "auto, baseline, v3",
        Isa::Baseline => "auto, baseline",
    };
    match v.to_ascii_lowercase().as_str() {
        "" | "auto" => Ok(auto()),
        "baseline" => Ok(Isa::Baseline),
        "v3" if v3_available() => Ok(Isa::V3),
        "v4" if v4_available() => Ok(Isa::V4),
        "v3" => Err(format!(
            "{ENV}=v3: this CPU lacks x86-64-v3 (AVX2, FMA, BMI1/2, LZCNT, MOVBE); allowed here: {}",
            here()
        )),
        "v4" => Err(format!(
            "{ENV}=v4: this CPU lacks x86-64-v4 (x86-64-v3 and AVX-512 F, BW, CD, DQ, VL); allowed here: {}",
            here()
        )),
        _ => Err(format!("{ENV}={v}: allowed values are auto, baseline, v3 and v4")),
    }
}

/// The widest path the CPU has.
fn auto() -> Isa {
    if v4_available() {
        Isa::V4
    } else if v3_available() {
        Isa::V3
    } else {
        Isa::Baseline
    }
}

const UNDECIDED: u8 = 0;
const BASELINE: u8 = 1;
const V3: u8 = 2;
const V4: u8 = 3;

static SELECTED: AtomicU8 = AtomicU8::new(UNDECIDED);

/// Whether this CPU can run the v3 path.
pub fn v3_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
            && std::arch::is_x86_feature_detected!("bmi1")
            && std::arch::is_x86_feature_detected!("bmi2")
            && std::arch::is_x86_feature_detected!("lzcnt")
            && std::arch::is_x86_feature_detected!("movbe")
            && std::arch::is_x86_feature_detected!("f16c")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether this CPU can run the v4 path (v3 and AVX-512 F, BW, CD, DQ, VL).
pub fn v4_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        v3_available()
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512cd")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The path in use: the one [`select`] chose, else the one [`ENV`] asks for ([`requested`];
/// an invalid value, which the binary refuses up front, counts as `auto`).
pub fn selected() -> Isa {
    match SELECTED.load(Ordering::Relaxed) {
        BASELINE => Isa::Baseline,
        V3 => Isa::V3,
        V4 => Isa::V4,
        _ => select(requested().unwrap_or_else(|_| auto())),
    }
}

/// Choose the path for the rest of the process (the tests compare them). Asking for a path
/// the CPU lacks selects the widest one below it; returns the path selected.
pub fn select(isa: Isa) -> Isa {
    let isa = match isa {
        Isa::V4 if !v4_available() => auto(),
        Isa::V3 if !v3_available() => Isa::Baseline,
        isa => isa,
    };
    let code = match isa {
        Isa::Baseline => BASELINE,
        Isa::V3 => V3,
        Isa::V4 => V4,
    };
    SELECTED.store(code, Ordering::Relaxed);
    isa
}

/// Run `f` on the selected path. For its body to be compiled for v3, `f` must be an
/// `#[inline(always)]` closure, and what it calls that matters `#[inline(always)]` too.
#[inline(always)]
pub fn hot<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if selected() != Isa::Baseline {
        // SAFETY: `selected` is V3 or V4 only when the CPU has every feature enabled below.
        return unsafe { on_v3(f) };
    }
    f()
}

/// [`hot`] for the pair loop of a law in lanes: on the v4 path compiled for AVX-512, where an
/// [`F8`](crate::lanes::F8) is one register and the law's lanes have 32 registers instead of
/// 16 (docs/performance.md, "AVX-512 for the laws in lanes").
#[inline(always)]
pub fn hot_lanes<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if selected() == Isa::V4 {
        // SAFETY: `selected` is V4 only when the CPU has every feature enabled below.
        return unsafe { on_v4(f) };
    }
    hot(f)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,fma,lzcnt,popcnt,f16c,movbe")]
unsafe fn on_v3<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(
    enable = "avx,avx2,bmi1,bmi2,fma,lzcnt,popcnt,f16c,movbe,avx512f,avx512bw,avx512cd,avx512dq,avx512vl"
)]
unsafe fn on_v4<R>(f: impl FnOnce() -> R) -> R {
    f()
}
