//! What the CPU can run, checked at run time.

/// Whether this CPU runs the AVX2 builds of the kernels (x86-64 only; elsewhere the one
/// portable build is already vectorised for the target).
pub(crate) fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}
