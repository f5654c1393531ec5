//! What the fused row kernels share ([`super::rows`], portable, and its AVX2 and NEON
//! kernels, `x86` and `neon`): the chunk of disparity lanes, the penalties and the narrow
//! path state.

/// Disparity lanes per chunk: one AVX2 vector of `u16` (two NEON vectors).
pub(crate) const LANES: usize = 16;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Pen {
    pub(crate) p1: u16,
    pub(crate) p2: u16,
}

/// A row path's state in `u8` lanes, for the narrow kernels (the vertical path's or a
/// diagonal's): the previous row's `[PAD8, L.., PAD8]` pixels and minima, and the current
/// row's.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
pub(crate) struct Vert8<'a> {
    pub(crate) l_prev: &'a [u8],
    pub(crate) m_prev: &'a [u16],
    pub(crate) l_cur: &'a mut [u8],
    pub(crate) m_cur: &'a mut [u16],
}
