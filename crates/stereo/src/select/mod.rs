//! Choosing a disparity from a pixel's cost curve: the winner ([`winner`]: the first
//! minimum), the uniqueness test (here) and the sub-pixel fit ([`subpixel`]); [`row`] holds
//! a row's selection scratch.

pub(crate) mod row;
mod subpixel;
mod winner;

use crate::base::params::{PostParams, Subpixel};
use crate::cost::UNSEARCHED;
pub(crate) use subpixel::subpixel_offset;
pub(crate) use winner::{Lane, argmin, argmin_u16};

/// Selects from a cost curve ([`UNSEARCHED`] where not searched): the winner `k` (ties to
/// the smallest) and its refined position, or `None` when nothing was searched or the
/// uniqueness test fails.
#[inline(always)]
pub(crate) fn select<T: Lane>(curve: &[T], post: &PostParams) -> Option<(usize, f32)> {
    select_with(curve, post, argmin(curve))
}

/// [`select`] given the curve's [`argmin`] (computed by whichever kernel suits the caller).
#[inline(always)]
pub(crate) fn select_with<T: Lane>(
    curve: &[T],
    post: &PostParams,
    min: Option<(T, usize)>,
) -> Option<(usize, f32)> {
    let (c1, k1) = min?;
    let c1 = c1.get();
    if c1 == UNSEARCHED {
        return None;
    }
    if post.uniqueness > 0 {
        let margin = 100 - post.uniqueness as u64;
        let beaten = curve.iter().enumerate().any(|(k, &c)| {
            let c = c.get();
            k.abs_diff(k1) > 1 && c != UNSEARCHED && (c as u64) * margin < (c1 as u64) * 100
        });
        if beaten {
            return None;
        }
    }
    let mut pos = k1 as f32;
    if post.subpixel != Subpixel::None && k1 > 0 && k1 + 1 < curve.len() {
        let (c0, c2) = (curve[k1 - 1].get(), curve[k1 + 1].get());
        if c0 != UNSEARCHED && c2 != UNSEARCHED {
            pos += subpixel_offset(post.subpixel, c0, c1, c2);
        }
    }
    Some((k1, pos))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniqueness_rejects_a_second_minimum_far_away() {
        let curve = [50u32, 10, 40, 60, 11, 70];
        let post = PostParams {
            uniqueness: 15,
            ..Default::default()
        };
        assert_eq!(select(&curve, &PostParams::default()).unwrap().0, 1);
        assert!(select(&curve, &post).is_none());
        let unique = [50u32, 10, 40, 60, 30, 70];
        assert_eq!(select(&unique, &post).unwrap().0, 1);
        assert!(select(&[UNSEARCHED; 3], &post).is_none());
    }
}
