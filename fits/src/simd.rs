//! Batch evaluation compiled twice: once for the baseline target, once with AVX2 + FMA
//! (chosen at run time), so that a method's `integrate_f32`, inlined into the batch loop,
//! is vectorised with gathers and fused multiply-adds where the CPU has them.
//!
//! Only for methods whose per-segment code is plain arithmetic: code that calls into libm
//! (`exp`, `erfc`) runs an order of magnitude slower inside the AVX2 version (AVX–SSE
//! transitions, measured 13× on `exact`), so such methods override `integrate_batch` with a
//! plain loop, or avoid libm (`analytic` uses the inlined [`crate::special::exp_neg`]).

use crate::segment::{Segment, SegmentMethod};

/// Runs `m.integrate_f32` over `segs` into `out`, with the best instruction set available.
#[inline]
pub fn batch<M: SegmentMethod + ?Sized>(m: &M, segs: &[Segment], out: &mut [[f32; 4]]) {
    dispatch(&PerSegment(m), segs, out)
}

/// The plain per-segment loop as a [`BatchKernel`].
struct PerSegment<'a, M: ?Sized>(&'a M);

impl<M: SegmentMethod + ?Sized> BatchKernel for PerSegment<'_, M> {
    #[inline(always)]
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]) {
        for (s, o) in segs.iter().zip(out.iter_mut()) {
            *o = self.0.integrate_f32(s.sf, s.sb, s.l);
        }
    }
}

/// A batch kernel whose [`run`](BatchKernel::run) is `#[inline(always)]`, so that
/// [`dispatch`] compiles it into its AVX2 + FMA version: how the staged batch kernels of
/// the table methods are multiversioned. Rust never contracts `a * b + c` into a fused
/// multiply-add on its own, so both versions give the same bits.
pub trait BatchKernel {
    /// Integrates `segs` into `out` (equal lengths).
    fn run(&self, segs: &[Segment], out: &mut [[f32; 4]]);
}

/// True where the CPU has AVX2 and FMA, what every `#[target_feature(enable = "avx2,fma")]`
/// path of the workspace requires (always false off x86_64). `std`'s detection caches the
/// answer: a load and a test per call.
#[inline(always)]
pub fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Runs `k` with the best instruction set available.
#[inline]
pub fn dispatch<K: BatchKernel>(k: &K, segs: &[Segment], out: &mut [[f32; 4]]) {
    assert_eq!(segs.len(), out.len(), "integrate_batch: length mismatch");
    #[cfg(target_arch = "x86_64")]
    {
        if avx2_fma() {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above).
            #[allow(unsafe_code)]
            unsafe {
                dispatch_avx2(k, segs, out)
            };
            return;
        }
    }
    k.run(segs, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dispatch_avx2<K: BatchKernel>(k: &K, segs: &[Segment], out: &mut [[f32; 4]]) {
    k.run(segs, out);
    // Leave the upper halves of the vector registers clean: measured here, returning with
    // them dirty made all later SSE code (libm's exp, the f64 integrators) 13× slower
    // until the next clear (the AVX–SSE transition penalty).
    std::arch::x86_64::_mm256_zeroupper();
}

/// Runs `f` compiled for AVX2 + FMA where the CPU has them (else as compiled for the
/// baseline target): the multiversioning of [`dispatch`] for code that is not a batch of
/// segments (the table builds' row loops). `f` and what it calls must be
/// `#[inline(always)]` to be compiled into the AVX2 version. Rust never contracts
/// `a * b + c` into a fused multiply-add on its own, so both versions give the same bits.
#[inline]
pub fn dispatch_fn<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if avx2_fma() {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above).
            #[allow(unsafe_code)]
            return unsafe { dispatch_fn_avx2(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dispatch_fn_avx2<R>(f: impl FnOnce() -> R) -> R {
    let r = f();
    // See `dispatch_avx2`.
    std::arch::x86_64::_mm256_zeroupper();
    r
}

/// Drives a staged kernel: `block` on every full block of `B` segments (fixed-size arrays,
/// so the stage loops have constant trip counts), `single` on the tail. Both must compute
/// the same values (the kernels' `integrate_f32` runs the same stages on one segment).
#[inline(always)]
pub fn for_blocks<const B: usize>(
    segs: &[Segment],
    out: &mut [[f32; 4]],
    mut block: impl FnMut(&[Segment; B], &mut [[f32; 4]; B]),
    mut single: impl FnMut(&Segment) -> [f32; 4],
) {
    let mut sc = segs.chunks_exact(B);
    let mut oc = out.chunks_exact_mut(B);
    for (s, o) in (&mut sc).zip(&mut oc) {
        block(
            s.try_into().expect("chunks_exact gives B"),
            o.try_into().expect("chunks_exact gives B"),
        );
    }
    for (s, o) in sc.remainder().iter().zip(oc.into_remainder()) {
        *o = single(s);
    }
}

/// `[c₀·k, c₁·k, c₂·k, a]`: colour lanes scaled by `k`, lane 3 replaced by the opacity `a`
/// (one multiply and one blend); the last step of the table kernels.
#[inline(always)]
pub fn scale_rgb_with_alpha(c: wide::f32x4, k: f32, a: f32) -> [f32; 4] {
    use wide::f32x4;
    let lane3 = f32x4::from([0.0, 0.0, 0.0, f32::from_bits(!0)]);
    lane3.blend(f32x4::splat(a), c * f32x4::splat(k)).to_array()
}

/// Four f64 lanes from `v`: the unaligned load of the hand-written AVX2 f64 loops
/// (`partial`'s stage 2 and α/ζ, the series lanes).
///
/// # Safety
/// The CPU must support AVX (every caller is an `avx2,fma` function).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_code)]
pub(crate) unsafe fn load4(v: &[f64; 4]) -> std::arch::x86_64::__m256d {
    // SAFETY: `v` is 32 readable bytes (unaligned loads allowed); AVX by the contract.
    unsafe { std::arch::x86_64::_mm256_loadu_pd(v.as_ptr()) }
}

/// [`load4`]'s store: `x` into `v`, which must hold exactly four lanes (else a panic).
///
/// # Safety
/// The CPU must support AVX (every caller is an `avx2,fma` function).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_code)]
pub(crate) unsafe fn store4(v: &mut [f64], x: std::arch::x86_64::__m256d) {
    let v: &mut [f64; 4] = v.try_into().expect("4 lanes");
    // SAFETY: `v` is 32 writable bytes (unaligned stores allowed); AVX by the contract.
    unsafe { std::arch::x86_64::_mm256_storeu_pd(v.as_mut_ptr(), x) }
}

/// `r` itself, through an empty `asm!` that the optimiser cannot see into but that declares
/// no memory access: called once per vector on a reference to run-time constants, it makes
/// the loop read them as memory operands (the compiler cannot hoist loads through a value
/// it does not know, nor, seeing them as constants, keep them in the constant pool and
/// broadcast them again on every vector when short of registers), without
/// `std::hint::black_box`'s memory clobber, which also made the compiler store and reload
/// the pointer and reload every other value it held in memory (the poly stage 3's four
/// permutation indices) on every vector. Elsewhere than x86_64, `r` unchanged.
#[inline(always)]
pub fn opaque<T>(r: &T) -> &T {
    #[cfg(target_arch = "x86_64")]
    {
        let mut p: *const T = r;
        // SAFETY: the template is a comment, so the asm executes nothing and leaves `p` as
        // it was: the pointer derived from `r`, valid for `r`'s lifetime; it touches no
        // memory and no stack (`nomem`, `nostack`) and keeps the flags.
        // (The asm receives the pointer but reads nothing through it: `nomem` is the point.)
        #[allow(unsafe_code, clippy::pointers_in_nomem_asm_block)]
        unsafe {
            std::arch::asm!("/* {0} */", inout(reg) p, options(nomem, nostack, preserves_flags));
            &*p
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        r
    }
}
