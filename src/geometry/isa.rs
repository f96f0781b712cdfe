//! Run-time choice of the instruction set for the ray queries. The BVH traversal and the
//! triangle tests are compiled twice: for the baseline target (SSE2 on x86-64) and, on x86-64,
//! for AVX2 (three-operand VEX encodings of the same SSE operations, no FMA), chosen when the
//! CPU supports it. Both perform the same floating-point operations in the same order, so they
//! return bit-identical results (tested in `geometry::bvh`); only the speed differs.
//!
//! `PATHSPACE_SIMD=portable` in the environment forces the baseline code (for comparisons).

#[cfg(target_arch = "x86_64")]
use std::sync::OnceLock;

/// True if the AVX2 build of the ray queries may run: the CPU has AVX2 and BMI1 and
/// `PATHSPACE_SIMD` is not `portable`. Decided once per process.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn avx2() -> bool {
    static AVX2: OnceLock<bool> = OnceLock::new();
    *AVX2.get_or_init(|| {
        std::env::var("PATHSPACE_SIMD").map_or(true, |v| v != "portable")
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("bmi1")
    })
}

/// The name of the ray-query build in use (`"avx2"` or `"portable"`), for statistics.
pub fn name() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        return "avx2";
    }
    "portable"
}
