//! What the fused row aggregation ([`super::rows`]) and its kernels ([`super::kernels`])
//! share: the chunk of disparity lanes, the penalties and the row paths' states.

/// Disparity lanes per chunk: one 256-bit vector of `u16` (see [`crate::base::lanes`]).
pub(crate) const LANES: usize = 16;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Pen {
    pub(crate) p1: u16,
    pub(crate) p2: u16,
}

/// The vertical path's row state: the previous row's `[PAD, L.., PAD]` pixels and
/// minima, and the current row's.
pub(crate) struct Vert<'a> {
    pub(crate) l_prev: &'a [u16],
    pub(crate) m_prev: &'a [u16],
    pub(crate) l_cur: &'a mut [u16],
    pub(crate) m_cur: &'a mut [u16],
}

/// A row path's state in `u8` lanes, for the narrow kernels (the vertical path's or a
/// diagonal's): the previous row's `[PAD8, L.., PAD8]` pixels and minima, and the current
/// row's.
pub(crate) struct Vert8<'a> {
    pub(crate) l_prev: &'a [u8],
    pub(crate) m_prev: &'a [u16],
    pub(crate) l_cur: &'a mut [u8],
    pub(crate) m_cur: &'a mut [u16],
}
