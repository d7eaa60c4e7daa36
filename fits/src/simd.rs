//! Batch evaluation compiled twice: once for the baseline target, once with AVX2 + FMA
//! (chosen at run time), so that a method's `integrate_f32`, inlined into the batch loop,
//! is vectorised with gathers and fused multiply-adds where the CPU has them.

use crate::segment::{Segment, SegmentMethod};

/// Runs `m.integrate_f32` over `segs` into `out`, with the best instruction set available.
#[inline]
pub fn batch<M: SegmentMethod + ?Sized>(m: &M, segs: &[Segment], out: &mut [[f32; 4]]) {
    assert_eq!(segs.len(), out.len(), "integrate_batch: length mismatch");
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above), which is the only
            // requirement of calling a `#[target_feature(enable = "avx2,fma")]` function.
            #[allow(unsafe_code)]
            unsafe {
                batch_avx2(m, segs, out)
            };
            return;
        }
    }
    batch_generic(m, segs, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn batch_avx2<M: SegmentMethod + ?Sized>(m: &M, segs: &[Segment], out: &mut [[f32; 4]]) {
    batch_generic(m, segs, out)
}

#[inline(always)]
fn batch_generic<M: SegmentMethod + ?Sized>(m: &M, segs: &[Segment], out: &mut [[f32; 4]]) {
    for (s, o) in segs.iter().zip(out.iter_mut()) {
        *o = m.integrate_f32(s.sf, s.sb, s.l);
    }
}
