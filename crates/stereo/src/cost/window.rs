//! What a window's cost needs of the frame: the window's rows and columns clipped to the
//! image, the texture measure over a rectangle, the ZNCC transform of a curve of `sum L*R`,
//! and the SGM normalisation's unit. Every per-row stage (dense rows, grid blocks, SGM
//! normalisation and selection) reads the frame through a [`Ctx`].

use crate::base::params::{Cost, MatchParams, Prefilter};
use crate::cost::pixel::UNSEARCHED;
use crate::cost::zncc::zncc_cost;
use crate::prepare::frame::Prepared;

/// What the per-row stages need to know about the frame.
pub(crate) struct Ctx<'a> {
    pub(crate) p: &'a MatchParams,
    pub(crate) w: usize,
    pub(crate) h: usize,
    pub(crate) prepared: &'a Prepared,
}

impl Ctx<'_> {
    pub(crate) fn rad(&self) -> usize {
        self.p.window.radius()
    }

    pub(crate) fn dmin(&self) -> usize {
        self.p.range.min() as usize
    }

    pub(crate) fn rows_of(&self, y: usize) -> (usize, usize) {
        let r = self.rad();
        (y.saturating_sub(r), (y + r).min(self.h - 1) + 1)
    }

    /// Columns `x - rx ..= x + rx`, clipped on the right, as a half-open range.
    pub(crate) fn cols_of(&self, x: usize, rx: usize) -> (usize, usize) {
        (x - rx, (x + rx).min(self.w - 1) + 1)
    }

    /// Whether the rectangle's mean horizontal gradient reaches the texture threshold.
    pub(crate) fn textured(&self, (x0, x1): (usize, usize), (y0, y1): (usize, usize)) -> bool {
        let Some(t) = &self.prepared.texture else {
            return true;
        };
        let area = ((x1 - x0) * (y1 - y0)) as f64;
        t.sum(x0, x1, y0, y1) as f64 >= self.p.post.texture_threshold as f64 * area
    }

    /// A pixel's curve of `sum L*R` turned into ZNCC costs in place (entries [`UNSEARCHED`]
    /// stay), for the window `xs x ys` at disparities `dmin + k`: the left window's sums
    /// once, the right one's from the integral images per disparity.
    pub(crate) fn zncc_curve(
        &self,
        curve: &mut [u32],
        dmin: usize,
        (x0, x1): (usize, usize),
        ys: (usize, usize),
    ) {
        let [l, ll, r, rr] = self.prepared.zncc.as_ref().expect("built for ZNCC");
        let (y0, y1) = ys;
        let n = ((x1 - x0) * (y1 - y0)) as u64;
        let (sl, sll) = (l.sum(x0, x1, y0, y1), ll.sum(x0, x1, y0, y1));
        for (k, c) in curve.iter_mut().enumerate() {
            if *c != UNSEARCHED {
                let d = dmin + k;
                let (sr, srr) = (
                    r.sum(x0 - d, x1 - d, y0, y1),
                    rr.sum(x0 - d, x1 - d, y0, y1),
                );
                *c = zncc_cost(n, sl, sll, sr, srr, *c as u64);
            }
        }
    }

    /// The largest per-pixel cost, for SGM normalisation (0: ZNCC, already normalised).
    pub(crate) fn unit(&self) -> u64 {
        let sobel = self.p.prefilter == Prefilter::XSobel;
        match self.p.cost {
            Cost::Sad if sobel => 62,
            Cost::Sad => 255,
            Cost::Ssd if sobel => 62 * 62,
            Cost::Ssd => 255 * 255,
            Cost::Census => self.p.census.bits() as u64,
            Cost::Zncc => 0,
        }
    }
}
