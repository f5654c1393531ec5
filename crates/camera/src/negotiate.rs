//! Choosing a capture format from what a camera offers.
//!
//! Pure: [`negotiate`] takes the offer (as the `v4l2` module reads it from a device, or
//! as a test writes it down) and the request, and returns the choice with its reasons.
//! The driver may still adjust the choice when it is applied; the `v4l2` module reports
//! what the camera actually gave.
//!
//! # Ranking
//!
//! Among the offered formats this crate can decode (see [`PixelFormat`]), or only the one
//! asked for with [`FormatChoice::Only`], candidates are compared by, in order:
//!
//! 1. the exact requested size is offered (calibrations and matchers are made for one
//!    size, so a different size is the bigger surprise than a different encoding);
//! 2. the requested frame rate is offered at that size (USB webcams often give YUYV
//!    only at low rates above 320x240, and MJPEG at full rate);
//! 3. the format preference: YUYV (the Y plane is the grey image, no decoding), GREY,
//!    UYVY, then MJPEG (a JPEG decode per frame, and JPEG artefacts in the matcher's
//!    input);
//! 4. the smallest size difference.
//!
//! When the size is not offered exactly, the nearest offered size is chosen (nearest by
//! `|dw| + |dh|`, ties to the larger size), and the caller has to accept it.

use std::fmt;

use crate::convert::{FourCc, PixelFormat};

/// Sizes a camera offers for one format.
#[derive(Debug, Clone, PartialEq)]
pub enum SizeOffer {
    /// One fixed size, with the frame rates offered at it (empty when not enumerable).
    Discrete {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Frame rates in frames per second.
        fps: Vec<f64>,
    },
    /// Any size in a range, in steps (continuous ranges have step 1).
    Stepwise {
        /// Smallest width.
        min_width: u32,
        /// Largest width.
        max_width: u32,
        /// Width step.
        step_width: u32,
        /// Smallest height.
        min_height: u32,
        /// Largest height.
        max_height: u32,
        /// Height step.
        step_height: u32,
    },
}

impl SizeOffer {
    /// Whether frames of exactly `width` x `height` can be had.
    pub fn contains(&self, width: u32, height: u32) -> bool {
        let on = |v: u32, min: u32, max: u32, step: u32| {
            (min..=max).contains(&v) && (v - min).is_multiple_of(step.max(1))
        };
        match *self {
            SizeOffer::Discrete {
                width: w,
                height: h,
                ..
            } => (w, h) == (width, height),
            SizeOffer::Stepwise {
                min_width,
                max_width,
                step_width,
                min_height,
                max_height,
                step_height,
            } => {
                on(width, min_width, max_width, step_width)
                    && on(height, min_height, max_height, step_height)
            }
        }
    }
}

/// One format a camera offers.
#[derive(Debug, Clone, PartialEq)]
pub struct OfferedFormat {
    /// Its four-character code.
    pub fourcc: FourCc,
    /// The driver's description, e.g. `YUYV 4:2:2`.
    pub description: String,
    /// Its sizes.
    pub sizes: Vec<SizeOffer>,
}

/// Which pixel formats negotiation may pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FormatChoice {
    /// The best decodable one by the ranking in the module docs. The default.
    #[default]
    Auto,
    /// Only this one.
    Only(PixelFormat),
}

/// What the caller wants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CaptureRequest {
    /// Width in pixels (default 320).
    pub width: u32,
    /// Height in pixels (default 240).
    pub height: u32,
    /// Frames per second (default 30).
    pub fps: f64,
    /// Formats allowed (default [`FormatChoice::Auto`]).
    pub format: FormatChoice,
}

impl Default for CaptureRequest {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            fps: 30.0,
            format: FormatChoice::Auto,
        }
    }
}

/// The chosen format.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Negotiated {
    /// Pixel format.
    pub format: PixelFormat,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Frame rate to ask for: the offered rate nearest the request, or the request
    /// itself when the camera does not enumerate rates.
    pub fps: f64,
    /// Whether the size is exactly the requested one.
    pub exact_size: bool,
}

impl fmt::Display for Negotiated {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {}x{} @ {} fps",
            self.format,
            self.width,
            self.height,
            fmt_fps(self.fps)
        )
    }
}

/// `30`, `7.5`: frame rates without trailing zeros.
pub(crate) fn fmt_fps(fps: f64) -> String {
    let s = format!("{fps:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Why no format could be chosen.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum NegotiationError {
    /// The camera offers nothing this crate can decode.
    #[error(
        "camera offers no format stereopilot can decode (offered: {offered}; supported: YUYV, GREY, UYVY, MJPG)"
    )]
    NothingDecodable {
        /// The offered fourccs, comma-separated.
        offered: String,
    },
    /// The format asked for is not offered.
    #[error("camera does not offer {wanted} (offered: {offered})")]
    NotOffered {
        /// The format asked for.
        wanted: PixelFormat,
        /// The offered fourccs, comma-separated.
        offered: String,
    },
    /// A format is offered without any frame size.
    #[error("camera lists {format} but no frame sizes for it")]
    NoSizes {
        /// The format.
        format: PixelFormat,
    },
}

/// Picks the format, size and rate to ask the camera for. See the module docs.
pub fn negotiate(
    offered: &[OfferedFormat],
    request: &CaptureRequest,
) -> Result<Negotiated, NegotiationError> {
    let offered_list = || {
        let v: Vec<String> = offered.iter().map(|o| o.fourcc.to_string()).collect();
        if v.is_empty() {
            "nothing".to_string()
        } else {
            v.join(", ")
        }
    };
    let candidates: Vec<(PixelFormat, &OfferedFormat)> = offered
        .iter()
        .filter_map(|o| PixelFormat::from_fourcc(o.fourcc).map(|f| (f, o)))
        .filter(|(f, _)| match request.format {
            FormatChoice::Auto => true,
            FormatChoice::Only(want) => *f == want,
        })
        .collect();
    if candidates.is_empty() {
        return Err(match request.format {
            FormatChoice::Auto => NegotiationError::NothingDecodable {
                offered: offered_list(),
            },
            FormatChoice::Only(wanted) => NegotiationError::NotOffered {
                wanted,
                offered: offered_list(),
            },
        });
    }
    let mut best: Option<(Key, Negotiated)> = None;
    let mut sizeless = None;
    for (format, offer) in candidates {
        let Some(choice) = best_size(format, offer, request) else {
            sizeless.get_or_insert(format);
            continue;
        };
        let key = Key {
            inexact: !choice.0.exact_size,
            slow: !choice.1,
            preference: PixelFormat::ALL
                .iter()
                .position(|f| *f == format)
                .unwrap_or(usize::MAX),
            distance: choice.2,
        };
        if best.as_ref().is_none_or(|(k, _)| key < *k) {
            best = Some((key, choice.0));
        }
    }
    match (best, sizeless) {
        (Some((_, n)), _) => Ok(n),
        (None, Some(format)) => Err(NegotiationError::NoSizes { format }),
        (None, None) => Err(NegotiationError::NothingDecodable {
            offered: offered_list(),
        }),
    }
}

#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Key {
    inexact: bool,
    slow: bool,
    preference: usize,
    distance: u64,
}

/// The best size of one format: `(choice, rate satisfied, size distance)`.
fn best_size(
    format: PixelFormat,
    offer: &OfferedFormat,
    req: &CaptureRequest,
) -> Option<(Negotiated, bool, u64)> {
    let mut best: Option<(u64, bool, Negotiated)> = None;
    for size in &offer.sizes {
        let (w, h, fps_list): (u32, u32, &[f64]) = match size {
            SizeOffer::Discrete { width, height, fps } => (*width, *height, fps),
            SizeOffer::Stepwise {
                min_width,
                max_width,
                step_width,
                min_height,
                max_height,
                step_height,
            } => (
                snap(req.width, *min_width, *max_width, *step_width),
                snap(req.height, *min_height, *max_height, *step_height),
                &[],
            ),
        };
        let distance = u64::from(w.abs_diff(req.width)) + u64::from(h.abs_diff(req.height));
        let (fps, fast) = if fps_list.is_empty() {
            (req.fps, true)
        } else {
            let nearest = fps_list
                .iter()
                .copied()
                .filter(|f| f.is_finite() && *f > 0.0)
                .min_by(|a, b| (a - req.fps).abs().total_cmp(&(b - req.fps).abs()))
                .unwrap_or(req.fps);
            (nearest, fps_list.iter().any(|f| *f >= req.fps * 0.99))
        };
        let n = Negotiated {
            format,
            width: w,
            height: h,
            fps,
            exact_size: distance == 0,
        };
        // Per format: nearest size first, then rate, then the larger size on ties.
        let better = match &best {
            None => true,
            Some((d, f, b)) => {
                (
                    distance,
                    !fast,
                    std::cmp::Reverse(u64::from(w) * u64::from(h)),
                ) < (
                    *d,
                    !*f,
                    std::cmp::Reverse(u64::from(b.width) * u64::from(b.height)),
                )
            }
        };
        if better {
            best = Some((distance, fast, n));
        }
    }
    best.map(|(d, f, n)| (n, f, d))
}

/// The value in `min..=max` on the step grid nearest to `want`.
fn snap(want: u32, min: u32, max: u32, step: u32) -> u32 {
    let (min, max) = (min.min(max), max.max(min));
    let step = step.max(1);
    let clamped = want.clamp(min, max);
    let k = (clamped - min + step / 2) / step;
    let v = min.saturating_add(k.saturating_mul(step));
    if v > max { v - step } else { v }
}

#[cfg(test)]
mod tests {
    #[test]
    fn size_offers_contain_exact_sizes_only() {
        let d = SizeOffer::Discrete {
            width: 320,
            height: 240,
            fps: vec![30.0],
        };
        assert!(d.contains(320, 240));
        assert!(!d.contains(320, 180));
        let s = SizeOffer::Stepwise {
            min_width: 160,
            max_width: 640,
            step_width: 16,
            min_height: 120,
            max_height: 480,
            step_height: 8,
        };
        assert!(s.contains(320, 240));
        assert!(!s.contains(328, 240), "off the width step");
        assert!(!s.contains(320, 490), "above the range");
        assert!(!s.contains(100, 240), "below the range");
    }

    use super::*;

    fn discrete(w: u32, h: u32, fps: &[f64]) -> SizeOffer {
        SizeOffer::Discrete {
            width: w,
            height: h,
            fps: fps.to_vec(),
        }
    }

    fn offer(code: &[u8; 4], sizes: Vec<SizeOffer>) -> OfferedFormat {
        OfferedFormat {
            fourcc: FourCc(*code),
            description: String::new(),
            sizes,
        }
    }

    /// What a typical UVC webcam offers: YUYV at low rates for large sizes, MJPEG fast.
    fn uvc_webcam() -> Vec<OfferedFormat> {
        vec![
            offer(
                b"YUYV",
                vec![
                    discrete(640, 480, &[30.0, 15.0]),
                    discrete(320, 240, &[30.0, 15.0]),
                    discrete(1280, 720, &[10.0, 5.0]),
                ],
            ),
            offer(
                b"MJPG",
                vec![
                    discrete(640, 480, &[30.0]),
                    discrete(320, 240, &[30.0]),
                    discrete(1280, 720, &[30.0]),
                ],
            ),
        ]
    }

    #[test]
    fn prefers_yuyv_at_the_requested_size() {
        let n = negotiate(&uvc_webcam(), &CaptureRequest::default()).unwrap();
        assert_eq!(n.format, PixelFormat::Yuyv);
        assert_eq!(
            (n.width, n.height, n.fps, n.exact_size),
            (320, 240, 30.0, true)
        );
        assert_eq!(n.to_string(), "YUYV 320x240 @ 30 fps");
    }

    #[test]
    fn falls_back_to_mjpeg_when_yuyv_is_too_slow_at_that_size() {
        let req = CaptureRequest {
            width: 1280,
            height: 720,
            ..CaptureRequest::default()
        };
        let n = negotiate(&uvc_webcam(), &req).unwrap();
        assert_eq!(n.format, PixelFormat::Mjpeg);
        assert_eq!((n.width, n.height, n.fps), (1280, 720, 30.0));
    }

    #[test]
    fn falls_back_to_mjpeg_when_yuyv_lacks_the_size() {
        let offers = vec![
            offer(b"YUYV", vec![discrete(640, 480, &[30.0])]),
            offer(b"MJPG", vec![discrete(320, 240, &[30.0])]),
        ];
        let n = negotiate(&offers, &CaptureRequest::default()).unwrap();
        assert_eq!(n.format, PixelFormat::Mjpeg);
    }

    #[test]
    fn forced_format_is_honoured_or_refused() {
        let req = CaptureRequest {
            format: FormatChoice::Only(PixelFormat::Mjpeg),
            ..CaptureRequest::default()
        };
        assert_eq!(
            negotiate(&uvc_webcam(), &req).unwrap().format,
            PixelFormat::Mjpeg
        );
        let only_yuyv = vec![offer(b"YUYV", vec![discrete(320, 240, &[30.0])])];
        let err = negotiate(&only_yuyv, &req).unwrap_err();
        assert_eq!(
            err,
            NegotiationError::NotOffered {
                wanted: PixelFormat::Mjpeg,
                offered: "YUYV".into()
            }
        );
    }

    #[test]
    fn undecodable_offers_are_a_clear_error() {
        let offers = vec![offer(b"H264", vec![discrete(320, 240, &[30.0])])];
        let err = negotiate(&offers, &CaptureRequest::default()).unwrap_err();
        assert!(err.to_string().contains("offered: H264"), "{err}");
        assert!(matches!(
            negotiate(&[], &CaptureRequest::default()),
            Err(NegotiationError::NothingDecodable { .. })
        ));
        let sizeless = vec![offer(b"YUYV", vec![])];
        assert_eq!(
            negotiate(&sizeless, &CaptureRequest::default()),
            Err(NegotiationError::NoSizes {
                format: PixelFormat::Yuyv
            })
        );
    }

    #[test]
    fn nearest_size_when_the_exact_one_is_missing() {
        let offers = vec![offer(
            b"YUYV",
            vec![
                discrete(352, 288, &[30.0]),
                discrete(176, 144, &[30.0]),
                discrete(640, 480, &[30.0]),
            ],
        )];
        let n = negotiate(&offers, &CaptureRequest::default()).unwrap();
        assert_eq!((n.width, n.height, n.exact_size), (352, 288, false));
    }

    #[test]
    fn stepwise_sizes_snap_to_the_grid() {
        let offers = vec![offer(
            b"GREY",
            vec![SizeOffer::Stepwise {
                min_width: 16,
                max_width: 1920,
                step_width: 16,
                min_height: 16,
                max_height: 1080,
                step_height: 16,
            }],
        )];
        let n = negotiate(
            &offers,
            &CaptureRequest {
                width: 330,
                ..CaptureRequest::default()
            },
        )
        .unwrap();
        assert_eq!((n.format, n.width, n.height), (PixelFormat::Grey, 336, 240));
        assert_eq!(snap(5000, 16, 1920, 16), 1920);
        assert_eq!(snap(0, 16, 1920, 16), 16);
        assert_eq!(snap(100, 10, 105, 20), 90);
    }

    #[test]
    fn nearest_rate_is_asked_for() {
        let offers = vec![offer(b"YUYV", vec![discrete(320, 240, &[5.0, 15.0, 25.0])])];
        let n = negotiate(&offers, &CaptureRequest::default()).unwrap();
        assert_eq!(n.fps, 25.0);
        assert_eq!(fmt_fps(7.5), "7.5");
    }
}
