//! The prepared frame: each image's prefilter or census codes, and the integral images of the
//! ZNCC statistics and the texture measure, in buffers owned from construction so that a frame
//! allocates nothing.

use crate::base::error::{bytes_of, try_zeroed};
use crate::base::image::{ImageView, Plane};
use crate::base::par::both;
use crate::base::params::{ConfigError, Cost, MatchParams, Prefilter};
use crate::prepare::census::census;
use crate::prepare::integral::{Integral, xgrad};
use crate::prepare::prefilter::xsobel;
use crate::prepare::rows::PxKind;

/// Transformed images (prefilter or census), owned so a frame allocates nothing.
#[derive(Debug, Default)]
pub(crate) struct Prepared {
    left: Vec<u8>,
    right: Vec<u8>,
    left_code: Vec<u64>,
    right_code: Vec<u64>,
    /// Census codes of at most 32 bits.
    left_code32: Vec<u32>,
    right_code32: Vec<u32>,
    /// Integral images of L, L^2, R, R^2 (ZNCC).
    pub(crate) zncc: Option<[Integral; 4]>,
    /// Integral image of the left image's horizontal gradient (texture threshold).
    pub(crate) texture: Option<Integral>,
}

impl Prepared {
    /// What [`Prepared::new`] allocates, as parts of a memory estimate.
    pub(crate) fn bytes(p: &MatchParams, (w, h): (u64, u64), parts: &mut Vec<(&'static str, u64)>) {
        let pixels = w.saturating_mul(h);
        let images = match PxKind::of(p) {
            _ if p.prefilter == Prefilter::XSobel => pixels.saturating_mul(2),
            PxKind::Codes32 => bytes_of::<u32>(pixels.saturating_mul(2)),
            PxKind::Codes => bytes_of::<u64>(pixels.saturating_mul(2)),
            PxKind::Bytes => 0,
        };
        if images > 0 {
            parts.push(("transformed images (prefilter or census codes)", images));
        }
        let zncc = if p.cost == Cost::Zncc { 4 } else { 0 };
        let integrals = zncc + u64::from(p.post.texture_threshold > 0.0);
        if integrals > 0 {
            let one = bytes_of::<u64>(w.saturating_add(1).saturating_mul(h.saturating_add(1)));
            parts.push((
                "integral images (ZNCC, texture threshold)",
                one.saturating_mul(integrals),
            ));
        }
    }

    /// The buffers `p` needs for `width x height` images.
    pub(crate) fn new(p: &MatchParams, width: usize, height: usize) -> Result<Self, ConfigError> {
        let pixels = Some(width * height);
        let mut prepared = Prepared::default();
        match p.cost {
            _ if p.prefilter == Prefilter::XSobel => {
                prepared.left = try_zeroed(pixels, "the prefiltered images")?;
                prepared.right = try_zeroed(pixels, "the prefiltered images")?;
            }
            Cost::Census if PxKind::of(p) == PxKind::Codes32 => {
                prepared.left_code32 = try_zeroed(pixels, "the census codes")?;
                prepared.right_code32 = try_zeroed(pixels, "the census codes")?;
            }
            Cost::Census => {
                prepared.left_code = try_zeroed(pixels, "the census codes")?;
                prepared.right_code = try_zeroed(pixels, "the census codes")?;
            }
            _ => {}
        }
        if p.cost == Cost::Zncc {
            prepared.zncc = Some(std::array::from_fn(|_| Integral::new(width, height)));
        }
        if p.post.texture_threshold > 0.0 {
            prepared.texture = Some(Integral::new(width, height));
        }
        Ok(prepared)
    }

    /// Prepares a pair: each image's prefilter or census codes beside the other's, the
    /// texture measure's integral image beside both, then the four ZNCC integral images side
    /// by side, on `pool`'s threads where there is one; the census on AVX2 or NEON vectors
    /// where `isa` says so (`(avx2, neon)`).
    pub(crate) fn run(
        &mut self,
        p: &MatchParams,
        left: &ImageView,
        right: &ImageView,
        pool: Option<&rayon::ThreadPool>,
        isa: (bool, bool),
    ) {
        let (w, h) = (left.width(), left.height());
        let Prepared {
            left: sl,
            right: sr,
            left_code,
            right_code,
            left_code32,
            right_code32,
            zncc,
            texture,
        } = self;
        let side = |img: &ImageView, sobel: &mut Vec<u8>, c: &mut Vec<u64>, c32: &mut Vec<u32>| {
            if p.prefilter == Prefilter::XSobel {
                xsobel(img, sobel);
            }
            match PxKind::of(p) {
                PxKind::Codes32 => census(img, p.census, c32, isa),
                PxKind::Codes => census(img, p.census, c, isa),
                PxKind::Bytes => {}
            }
        };
        // (Only where there is something to split: waking a thread costs more than nothing.)
        let sides = p.prefilter == Prefilter::XSobel || PxKind::of(p) != PxKind::Bytes;
        both(
            pool.filter(|_| texture.is_some()),
            || {
                both(
                    pool.filter(|_| sides),
                    || side(left, sl, left_code, left_code32),
                    || side(right, sr, right_code, right_code32),
                )
            },
            || {
                if let Some(t) = texture {
                    t.build(h, |x, y| xgrad(left, x, y));
                }
            },
        );
        if let Some([l, ll, r, rr]) = zncc {
            // The statistics are of the values correlated: prefiltered or raw.
            let sobel = p.prefilter == Prefilter::XSobel;
            let (pl, pr) = (&*sl, &*sr);
            let lv = |x: usize, y: usize| if sobel { pl[y * w + x] } else { left.get(x, y) } as u64;
            let rv = |x: usize, y: usize| if sobel { pr[y * w + x] } else { right.get(x, y) } as u64;
            both(
                pool,
                || {
                    both(
                        pool,
                        || l.build(h, lv),
                        || ll.build(h, |x, y| lv(x, y).pow(2)),
                    )
                },
                || {
                    both(
                        pool,
                        || r.build(h, rv),
                        || rr.build(h, |x, y| rv(x, y).pow(2)),
                    )
                },
            );
        }
    }

    /// The grey values the costs read: prefiltered, or the images themselves.
    pub(crate) fn grey<'a>(
        &'a self,
        p: &MatchParams,
        left: &ImageView<'a>,
        right: &ImageView<'a>,
    ) -> (Plane<'a, u8>, Plane<'a, u8>) {
        if p.prefilter == Prefilter::XSobel {
            let w = left.width();
            (
                Plane::new(&self.left[..], w, w),
                Plane::new(&self.right[..], w, w),
            )
        } else {
            (left.plane(), right.plane())
        }
    }

    /// The census codes of 64 bits, each image's.
    pub(crate) fn codes(&self, w: usize) -> (Plane<'_, u64>, Plane<'_, u64>) {
        (
            Plane::new(&self.left_code[..], w, w),
            Plane::new(&self.right_code[..], w, w),
        )
    }

    /// The census codes of at most 32 bits, each image's.
    pub(crate) fn codes32(&self, w: usize) -> (Plane<'_, u32>, Plane<'_, u32>) {
        (
            Plane::new(&self.left_code32[..], w, w),
            Plane::new(&self.right_code32[..], w, w),
        )
    }
}
