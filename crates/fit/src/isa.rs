//! Runtime choice of the instruction set the lane kernels ([`crate::lanes`]) run with,
//! made once per batch workspace, without `unsafe` in this crate: `pulp` checks the CPU
//! and calls our kernel inside a function compiled with that set's target features; the
//! kernel is fixed-width `[f64; 8]` lanes, its hot loops written on the set's vectors
//! (`lanes::Lanes`: pulp's `f64x4` for AVX2, whole F8s left to the compiler in the
//! baseline copy).
//! Binaries stay portable (no `target-cpu`): the baseline copy runs anywhere.

use crate::lanes::{self, LANES, LaneBufs, LaneProblem, Settings};
use crate::problem::Problem;
use crate::solver::Outcome;
use crate::{FitError, Landmarks};

/// The instruction set of [`Fitter::fit_many`](crate::Fitter::fit_many)'s lane kernels.
/// Every set gives the same bytes; they differ only in speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum InstructionSet {
    /// The target's baseline vectors (SSE2 on x86-64, NEON on aarch64): always available.
    Baseline,
    /// x86-64-v3: AVX2 (and FMA, which the kernels never use: no contraction).
    Avx2,
}

impl InstructionSet {
    /// The widest set this CPU supports.
    ///
    /// There is no AVX-512 copy: built with pulp's `x86-v4` on a Sapphire Rapids–class
    /// Xeon, it was 10–30 % slower than AVX2 (LLVM vectorised the loops *across* the lane
    /// arrays with masked gathers and scatters, which AVX2 lacks; with those disabled it
    /// was still no faster: the kernels are bound by latency and the per-lane scalar
    /// steps, not vector width). Built again on a Zen 4 EPYC with the kernels on explicit
    /// vectors (2026-12-20), it was as fast as AVX2 for `Paper` and ≈ 10 % faster for
    /// `Exact`, but pulp's `x86-v4` feature also switches faer to AVX-512, which changes
    /// the bits of model building (the committed demo fixture no longer reproduced).
    pub fn detect() -> Self {
        Self::available().last().copied().unwrap_or(Self::Baseline)
    }

    /// Every set this CPU supports, narrowest first.
    pub fn available() -> Vec<Self> {
        let mut v = vec![Self::Baseline];
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        if pulp::x86::V3::try_new().is_some() {
            v.push(Self::Avx2);
        }
        v
    }

    /// A short name for reports (`baseline`, `avx2`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
        }
    }
}

impl std::fmt::Display for InstructionSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A single-fit kernel call for [`widest`]: `run` must be `#[inline(always)]` and call
/// only `#[inline(always)]` code, so that all of it is compiled into the dispatched copy
/// (a closure would stay an out-of-line baseline function).
pub(crate) trait SingleKernel {
    type Output;
    fn run<S: pulp::Simd>(self, simd: S) -> Self::Output;
}

/// Runs `k` inside a function compiled for `isa` (None: the widest set this CPU has), so
/// that the single-fit kernels (the 26 × 26 Cholesky, its solves) get AVX2 when there is
/// one. The instructions differ only in width: no fused multiply-add (Rust never
/// contracts), so every set gives the same bits. The CPU check is a cached load, far
/// below the cost of one kernel.
#[inline(always)]
pub(crate) fn widest<K: SingleKernel>(isa: Option<InstructionSet>, k: K) -> K::Output {
    struct Call<K>(K);
    impl<K: SingleKernel> pulp::WithSimd for Call<K> {
        type Output = K::Output;

        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, simd: S) -> K::Output {
            self.0.run(simd)
        }
    }
    #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
    if isa != Some(InstructionSet::Baseline)
        && let Some(simd) = pulp::x86::V3::try_new()
    {
        return pulp::Simd::vectorize(simd, Call(k));
    }
    let _ = isa;
    k.run(pulp::Scalar::new())
}

/// One batch's arguments, for `pulp`'s dispatch.
struct Kernel<'a> {
    p: &'a Problem,
    basis: &'a [f64],
    lp: &'a LaneProblem,
    b: &'a mut LaneBufs,
    s: Settings,
}

impl pulp::WithSimd for Kernel<'_> {
    type Output = [Result<Outcome, FitError>; LANES];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        lanes::fit_lanes(simd, self.p, self.basis, self.lp, self.b, self.s)
    }
}

/// [`lanes::fit_lanes`] compiled for `isa` (the baseline copy if the CPU lacks it).
pub(crate) fn fit_lanes(
    isa: InstructionSet,
    p: &Problem,
    basis: &[f64],
    lp: &LaneProblem,
    b: &mut LaneBufs,
    s: Settings,
) -> [Result<Outcome, FitError>; LANES] {
    let k = Kernel { p, basis, lp, b, s };
    match isa {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        InstructionSet::Avx2 => match pulp::x86::V3::try_new() {
            Some(simd) => pulp::Simd::vectorize(simd, k),
            None => baseline(k),
        },
        _ => baseline(k),
    }
}

/// The baseline copy, kept out of line so that it is one function like the others.
#[inline(never)]
fn baseline(k: Kernel<'_>) -> [Result<Outcome, FitError>; LANES] {
    lanes::fit_lanes(lanes::Plain, k.p, k.basis, k.lp, k.b, k.s)
}

/// One mask group's `Exact` fits, for `pulp`'s dispatch.
struct ExactKernel<'a, E> {
    p: &'a Problem,
    basis: &'a [f64],
    rows: &'a [&'a Landmarks],
    lp: &'a mut LaneProblem,
    b: &'a mut LaneBufs,
    s: Settings,
    emit: &'a mut E,
}

impl<E: FnMut(usize, Result<Outcome, FitError>, &[f64])> pulp::WithSimd for ExactKernel<'_, E> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        lanes::exact_group(
            simd, self.p, self.basis, self.rows, self.lp, self.b, self.s, self.emit,
        )
    }
}

/// [`lanes::exact_group`] compiled for `isa` (the baseline copy if the CPU lacks it).
#[allow(
    clippy::too_many_arguments,
    reason = "the kernel's arguments, plus the set"
)]
pub(crate) fn exact_group<E: FnMut(usize, Result<Outcome, FitError>, &[f64])>(
    isa: InstructionSet,
    p: &Problem,
    basis: &[f64],
    rows: &[&Landmarks],
    lp: &mut LaneProblem,
    b: &mut LaneBufs,
    s: Settings,
    emit: &mut E,
) {
    let k = ExactKernel {
        p,
        basis,
        rows,
        lp,
        b,
        s,
        emit,
    };
    match isa {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        InstructionSet::Avx2 => match pulp::x86::V3::try_new() {
            Some(simd) => pulp::Simd::vectorize(simd, k),
            None => exact_baseline(k),
        },
        _ => exact_baseline(k),
    }
}

/// The baseline copy of [`exact_group`].
#[inline(never)]
fn exact_baseline<E: FnMut(usize, Result<Outcome, FitError>, &[f64])>(k: ExactKernel<'_, E>) {
    lanes::exact_group(lanes::Plain, k.p, k.basis, k.rows, k.lp, k.b, k.s, k.emit)
}
