//! The SGM stage's settings ([`crate::sgm`]): penalties, paths, and the bound that keeps the
//! aggregated sums in `u16`.

use thiserror::Error;

/// Costs in the SGM volume are normalised to `0..=SGM_MAX_COST`.
pub(crate) const SGM_MAX_COST: u16 = 63;

/// Why a set of SGM parameters or a call to [`crate::sgm::Aggregator::aggregate`] was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum SgmError {
    /// `p1` is zero.
    #[error("SGM penalty p1 is 0; it must be at least 1, or one-disparity steps are free")]
    ZeroP1,
    /// `p1 > p2`.
    #[error("SGM penalties p1 = {p1} > p2 = {p2}; the large-jump penalty p2 must be at least p1")]
    P1AboveP2 {
        /// Penalty for a disparity change of one.
        p1: u16,
        /// Penalty for a larger disparity change.
        p2: u16,
    },
    /// `paths * (max_cost + p2) > u16::MAX`: the aggregated sum could overflow `u16`.
    #[error(
        "{paths} paths x (max cost {max_cost} + p2 {p2}) = {} exceeds {}; lower p2 or the costs",
        *paths as u64 * (*max_cost as u64 + *p2 as u64),
        u16::MAX
    )]
    SumOverflow {
        /// Number of aggregated paths (4 or 8).
        paths: usize,
        /// Largest cost the caller said the volume holds.
        max_cost: u16,
        /// Penalty for a larger disparity change.
        p2: u16,
    },
    /// `cost` or `out` does not have the length the aggregator was built for.
    #[error(
        "{what} has {got} entries, but the aggregator is for {width}x{height}x{ndisp} = {want}"
    )]
    LengthMismatch {
        /// Which buffer: "cost" or "out".
        what: &'static str,
        /// Its length.
        got: usize,
        /// `width * height * ndisp`.
        want: usize,
        /// Image width the aggregator was built for.
        width: usize,
        /// Image height the aggregator was built for.
        height: usize,
        /// Number of disparities the aggregator was built for.
        ndisp: usize,
    },
    /// The cost volume holds a value above the `max_cost` it was said to be bounded by.
    #[error("cost volume entry {index} is {value}, above the stated max_cost {max_cost}")]
    CostAboveMax {
        /// Index of the first offending entry in the `[y][x][k]` volume.
        index: usize,
        /// Its value.
        value: u16,
        /// The bound the caller stated.
        max_cost: u16,
    },
}

/// Which directions are aggregated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Paths {
    /// Left to right, right to left, top to bottom and bottom to top.
    Four,
    /// The four of [`Paths::Four`] plus the four diagonals (default): fewer streaks along the
    /// scan directions, at about twice the time.
    #[default]
    Eight,
}

impl Paths {
    /// Number of paths: 4 or 8.
    pub const fn count(self) -> usize {
        match self {
            Paths::Four => 4,
            Paths::Eight => 8,
        }
    }

    /// Each path's step `(dx, dy)` from `p - r` to `p`; `dy > 0` goes down the image.
    pub fn steps(self) -> &'static [(isize, isize)] {
        const STEPS: [(isize, isize); 8] = [
            (1, 0),
            (-1, 0),
            (0, 1),
            (0, -1),
            (1, 1),
            (-1, 1),
            (1, -1),
            (-1, -1),
        ];
        &STEPS[..self.count()]
    }
}

/// Smoothness penalties and paths of semi-global aggregation.
///
/// The defaults suit census-transform Hamming costs over a 9x7 window (costs in `0..=63`); they
/// are libSGM's and OpenCV `StereoSGM`'s defaults for that cost. For costs of another range,
/// scale both penalties with it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SgmParams {
    /// Penalty for a disparity change of one between neighbours along a path: slanted surfaces.
    /// At least 1. Default 10.
    pub p1: u16,
    /// Penalty for a larger disparity change: depth edges. At least `p1`. Default 120, about
    /// two census costs' worth, so a jump needs a clearly better match to win.
    pub p2: u16,
    /// Directions aggregated. Default [`Paths::Eight`].
    pub paths: Paths,
}

impl Default for SgmParams {
    /// `p1 = 10`, `p2 = 120`, [`Paths::Eight`].
    fn default() -> Self {
        Self {
            p1: 10,
            p2: 120,
            paths: Paths::Eight,
        }
    }
}

impl SgmParams {
    /// Checks `1 <= p1 <= p2` and that `p2` leaves room for some costs:
    /// `paths * p2 <= u16::MAX` (the bound of [`SgmParams::check_max_cost`] at `max_cost = 0`).
    pub fn validate(&self) -> Result<(), SgmError> {
        if self.p1 == 0 {
            return Err(SgmError::ZeroP1);
        }
        if self.p1 > self.p2 {
            return Err(SgmError::P1AboveP2 {
                p1: self.p1,
                p2: self.p2,
            });
        }
        self.check_max_cost(0)
    }

    /// Checks `paths * (max_cost + p2) <= u16::MAX`, so the aggregated sum of a volume with
    /// costs in `0..=max_cost` fits in `u16`. Call it once when building a matcher, so that
    /// [`crate::sgm::Aggregator::aggregate`] cannot refuse a frame for it.
    pub fn check_max_cost(&self, max_cost: u16) -> Result<(), SgmError> {
        let paths = self.paths.count();
        if paths as u64 * (max_cost as u64 + self.p2 as u64) > u16::MAX as u64 {
            Err(SgmError::SumOverflow {
                paths,
                max_cost,
                p2: self.p2,
            })
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        let p = SgmParams::default();
        assert_eq!((p.p1, p.p2, p.paths), (10, 120, Paths::Eight));
        assert_eq!(p.validate(), Ok(()));
        assert_eq!(p.check_max_cost(63), Ok(()));
    }

    #[test]
    fn zero_p1_is_refused() {
        let p = SgmParams {
            p1: 0,
            ..SgmParams::default()
        };
        assert_eq!(p.validate(), Err(SgmError::ZeroP1));
    }

    #[test]
    fn p1_above_p2_is_refused_with_values() {
        let p = SgmParams {
            p1: 9,
            p2: 8,
            paths: Paths::Four,
        };
        assert_eq!(p.validate(), Err(SgmError::P1AboveP2 { p1: 9, p2: 8 }));
    }

    #[test]
    fn equal_penalties_are_allowed() {
        let p = SgmParams {
            p1: 8,
            p2: 8,
            paths: Paths::Eight,
        };
        assert_eq!(p.validate(), Ok(()));
    }

    #[test]
    fn p2_alone_can_overflow() {
        // 8 * 8192 = 65536 > 65535; 4 * 8192 fits.
        let eight = SgmParams {
            p1: 1,
            p2: 8192,
            paths: Paths::Eight,
        };
        assert_eq!(
            eight.validate(),
            Err(SgmError::SumOverflow {
                paths: 8,
                max_cost: 0,
                p2: 8192
            })
        );
        let four = SgmParams {
            paths: Paths::Four,
            ..eight
        };
        assert_eq!(four.validate(), Ok(()));
    }

    #[test]
    fn max_cost_bound_is_exact() {
        let p = SgmParams {
            p1: 1,
            p2: 100,
            paths: Paths::Eight,
        };
        // 8 * (8091 + 100) = 65528 fits; 8 * (8092 + 100) = 65536 does not.
        assert_eq!(p.check_max_cost(8091), Ok(()));
        assert!(matches!(
            p.check_max_cost(8092),
            Err(SgmError::SumOverflow { paths: 8, .. })
        ));
        // No u16 overflow in the check itself.
        assert!(p.check_max_cost(u16::MAX).is_err());
    }

    #[test]
    fn errors_print_their_values() {
        let e = SgmError::SumOverflow {
            paths: 8,
            max_cost: 8092,
            p2: 100,
        };
        assert!(e.to_string().contains("65536"), "{e}");
    }
}
