//! The pixel rows the cost kernels read: a right row reversed, so that `R[x - d]` runs
//! forward as `d` grows, the row pairs entering and leaving a window, and the buffers that
//! hold them for each pixel type.

use crate::base::params::{Cost, MatchParams};

/// A right-image row reversed and padded: `rev[(w - 1 - x + dmin) + k] = R[x - dmin - k]`,
/// with pad values where `x - dmin - k < 0` (their costs are never searched).
#[inline]
pub(crate) fn reversed<T: Copy>(row: &[T], pad: T, out: &mut [T]) {
    let w = row.len();
    for (o, &v) in out[..w].iter_mut().zip(row.iter().rev()) {
        *o = v;
    }
    out[w..].fill(pad);
}

/// A left row and the matching reversed right row.
pub(crate) type RowPair<'a, T> = Option<(&'a [T], &'a [T])>;

/// Row buffers for the kernel: the reversed right rows entering and leaving the window.
#[derive(Debug)]
pub(crate) struct RowBuffers<T> {
    pub(crate) add: Vec<T>,
    pub(crate) sub: Vec<T>,
}

/// Which pixels the kernels read: grey values, census codes of up to 32 or of 64 bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PxKind {
    Bytes,
    Codes32,
    Codes,
}

impl PxKind {
    /// The pixels the kernels read for these parameters.
    pub(crate) fn of(p: &MatchParams) -> Self {
        match p.cost {
            Cost::Census if p.census.bits() <= 32 => PxKind::Codes32,
            Cost::Census => PxKind::Codes,
            _ => PxKind::Bytes,
        }
    }
}

/// Row buffers for each pixel type; only the one in use has its full size.
#[derive(Debug)]
pub(crate) struct PxBuffers {
    bytes: RowBuffers<u8>,
    codes32: RowBuffers<u32>,
    codes: RowBuffers<u64>,
}

impl PxBuffers {
    /// The bytes [`PxBuffers::new`] allocates: two reversed rows of `width + nd + dmin`
    /// pixels of `kind`.
    pub(crate) fn bytes(kind: PxKind, width: u64, nd: u64, dmin: u64) -> u64 {
        let px = match kind {
            PxKind::Bytes => 1,
            PxKind::Codes32 => 4,
            PxKind::Codes => 8,
        };
        width
            .saturating_add(nd)
            .saturating_add(dmin)
            .saturating_mul(2 * px)
    }

    pub(crate) fn new(kind: PxKind, width: usize, nd: usize, dmin: usize) -> Self {
        let w = |k: PxKind| if k == kind { width } else { 0 };
        Self {
            bytes: RowBuffers::new(w(PxKind::Bytes), nd, dmin, 0),
            codes32: RowBuffers::new(w(PxKind::Codes32), nd, dmin, 0),
            codes: RowBuffers::new(w(PxKind::Codes), nd, dmin, 0),
        }
    }
}

/// The pixel types the kernels read, and where [`PxBuffers`] keeps their row buffers.
pub(crate) trait StripPx: Copy + Default + Send + Sync {
    fn pick(b: &mut PxBuffers) -> &mut RowBuffers<Self>;
}

impl StripPx for u8 {
    fn pick(b: &mut PxBuffers) -> &mut RowBuffers<u8> {
        &mut b.bytes
    }
}

impl StripPx for u32 {
    fn pick(b: &mut PxBuffers) -> &mut RowBuffers<u32> {
        &mut b.codes32
    }
}

impl StripPx for u64 {
    fn pick(b: &mut PxBuffers) -> &mut RowBuffers<u64> {
        &mut b.codes
    }
}

impl<T: Copy> RowBuffers<T> {
    pub(crate) fn new(width: usize, nd: usize, dmin: usize, pad: T) -> Self {
        Self {
            add: vec![pad; width + nd + dmin],
            sub: vec![pad; width + nd + dmin],
        }
    }

    /// The first buffer, for kernels that need one reversed row at a time.
    pub(crate) fn one(&mut self) -> &mut [T] {
        &mut self.add
    }
}
