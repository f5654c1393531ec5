//! The pixel rows the cost kernels read: a right row reversed, so that `R[x - d]` runs
//! forward as `d` grows, and the row pairs entering and leaving a window.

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
