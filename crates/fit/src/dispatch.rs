//! The instruction set the kernels run with, and the dispatch into it: [`InstructionSet`]
//! (chosen once per workspace), [`widest`] for the single-fit kernels and [`vectorize`]
//! for the lane kernels ([`crate::lanes`]). No `unsafe` in this crate: `pulp` checks the
//! CPU and calls the kernel inside a function compiled with that set's target features.
//! The lane kernels work on fixed-width `[f64; 8]` lanes, their hot loops written on the
//! set's vectors (pulp's `f64x4` for AVX2, whole F8s left to the compiler in the baseline
//! copy). Binaries stay portable (no `target-cpu`): the baseline copy runs anywhere.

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
    /// There is no AVX-512 copy: the kernels are bound by latency and by the per-lane
    /// scalar steps more than by vector width, so it gains little, and pulp's `x86-v4`
    /// feature also switches faer to AVX-512, which changes the bits of model building.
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

/// Runs the lane kernel `k` inside a function compiled for `isa` if this CPU has it, else
/// `baseline(k)`, the caller's out-of-line copy for the target's baseline (the lanes run
/// it on whole F8s, not on [`pulp::Scalar`]).
#[inline(always)]
pub(crate) fn vectorize<K: pulp::WithSimd>(
    isa: InstructionSet,
    k: K,
    baseline: impl FnOnce(K) -> K::Output,
) -> K::Output {
    match isa {
        #[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
        InstructionSet::Avx2 => match pulp::x86::V3::try_new() {
            Some(simd) => pulp::Simd::vectorize(simd, k),
            None => baseline(k),
        },
        _ => baseline(k),
    }
}
