//! The presets and the named settings of a matching method, as every front end spells them.
//!
//! The command line (`--preset balanced --window 7`) and the Python package
//! (`Matcher(preset="balanced", window=7)`) take the same settings under the same names, with
//! the same meaning and the same refusals. This module is that one definition: [`Preset`]s,
//! [`Overrides`] (each setting optional, a given one overriding the preset) and
//! [`Overrides::params`], which turns them into validated-in-isolation [`MatchParams`] or a
//! [`MethodError`] whose message is the command line's. Front ends only parse their own
//! syntax (clap flags, Python keywords) into [`Overrides`]; the names of the choices are here
//! too ([`Choice`]), so a front end without clap spells them as the command line does.
//!
//! Nothing here knows an image size: [`MatchParams::validate_for`] and [`crate::Matcher::new`]
//! check the range against the image.

use thiserror::Error;

use crate::aggregate::sgm::{Paths, SgmParams};
use crate::post::segment::SegmentParams;
use crate::{
    CensusWindow, ConfigError, Cost, DisparityRange, MatchParams, Mode, PostParams, Prefilter,
    Speckle, Subpixel, Window,
};

/// Why a method was refused; the messages are the command line's (they name its flags).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MethodError {
    /// A value the parameter types refuse (an even window, an empty range, ...).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// `census` is not `WxH`.
    #[error("--census {0:?}: expected WxH, e.g. 9x7")]
    CensusSyntax(String),
    /// SGM aggregates 4 or 8 paths.
    #[error("--paths {0}: SGM aggregates 4 or 8 paths")]
    Paths(u32),
    /// A `seg_*` setting while the segmentation-guided fill is off, where it would do nothing.
    #[error("{0} sets the segmentation-guided fill, which is off: add --segments")]
    SegmentsOff(&'static str),
    /// A choice spelled as none of its names.
    #[error("invalid value '{value}' for '--{flag}': expected one of {expected}")]
    Choice {
        /// The setting, as the command line's flag without the dashes.
        flag: &'static str,
        /// What was given.
        value: String,
        /// The names allowed, comma-separated.
        expected: String,
    },
}

/// A setting with a fixed set of names: how the command line spells each value.
pub trait Choice: Sized + Copy + 'static {
    /// The flag this choice belongs to, without the dashes.
    const FLAG: &'static str;
    /// Every value with its name, in the command line's order.
    const NAMES: &'static [(&'static str, Self)];

    /// The value named `name`, or the command line's refusal.
    fn parse(name: &str) -> Result<Self, MethodError> {
        Self::NAMES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
            .ok_or_else(|| MethodError::Choice {
                flag: Self::FLAG,
                value: name.to_string(),
                expected: Self::NAMES
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

impl Choice for Cost {
    const FLAG: &'static str = "cost";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("sad", Cost::Sad),
        ("ssd", Cost::Ssd),
        ("census", Cost::Census),
        ("zncc", Cost::Zncc),
    ];
}

impl Choice for Mode {
    const FLAG: &'static str = "mode";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("dense", Mode::Dense),
        ("grid", Mode::Grid),
        ("sgm", Mode::Sgm),
    ];
}

impl Choice for Subpixel {
    const FLAG: &'static str = "subpixel";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("none", Subpixel::None),
        ("parabola", Subpixel::Parabola),
        ("equiangular", Subpixel::Equiangular),
    ];
}

impl Choice for Prefilter {
    const FLAG: &'static str = "prefilter";
    const NAMES: &'static [(&'static str, Self)] =
        &[("none", Prefilter::None), ("xsobel", Prefilter::XSobel)];
}

impl Choice for Preset {
    const FLAG: &'static str = "preset";
    const NAMES: &'static [(&'static str, Self)] = &[
        ("fast", Preset::Fast),
        ("balanced", Preset::Balanced),
        ("quality", Preset::Quality),
        ("steer", Preset::Steer),
        ("planes", Preset::Planes),
    ];
}

/// A named starting point; [`Overrides`] change it setting by setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Preset {
    /// Grid census 5x5, block 9: the original design's speed trick, made brightness-robust.
    Fast,
    /// Dense census 5x5, window 9, LR check 1, parabola sub-pixel, speckles (100 px, range 1),
    /// holes filled: the best local method.
    Balanced,
    /// SGM on census 5x5 (window 1, P1 6, P2 60, 8 paths), LR check 1, parabola sub-pixel,
    /// speckles (100 px, range 1), holes filled.
    Quality,
    /// For steering: balanced without hole filling and with a texture threshold of 2, so
    /// that what the matcher is unsure of stays invalid.
    Steer,
    /// Steer plus the segmentation-guided plane fill ([`crate::segment`]).
    Planes,
}

impl Preset {
    /// The preset's name, as the command line spells it.
    pub fn name(self) -> &'static str {
        Self::NAMES
            .iter()
            .find(|(_, p)| *p == self)
            .map_or("?", |(n, _)| n)
    }

    /// The preset's parameters (disparities `0..64`, the library default range).
    pub fn params(self) -> MatchParams {
        let post = PostParams {
            subpixel: Subpixel::Parabola,
            lr_check: Some(1),
            speckle: Some(Speckle {
                max_size: 100,
                max_diff: 1.0,
            }),
            fill_holes: true,
            ..Default::default()
        };
        let base = MatchParams {
            cost: Cost::Census,
            census: CensusWindow::new(5, 5).expect("valid census window"),
            window: Window::new(9).expect("odd"),
            ..Default::default()
        };
        match self {
            Preset::Fast => MatchParams {
                mode: Mode::Grid,
                ..base
            },
            Preset::Balanced => MatchParams {
                mode: Mode::Dense,
                post,
                ..base
            },
            Preset::Steer => MatchParams {
                mode: Mode::Dense,
                post: PostParams {
                    fill_holes: false,
                    texture_threshold: 2.0,
                    ..post
                },
                ..base
            },
            Preset::Planes => {
                let steer = Preset::Steer.params();
                MatchParams {
                    post: PostParams {
                        segments: Some(SegmentParams::default()),
                        ..steer.post
                    },
                    ..steer
                }
            }
            Preset::Quality => MatchParams {
                mode: Mode::Sgm,
                window: Window::new(1).expect("odd"),
                sgm: SgmParams {
                    p1: 6,
                    p2: 60,
                    paths: Paths::Eight,
                },
                post,
                ..base
            },
        }
    }
}

/// Every matching setting, each optional: a given one overrides the preset (or, without a
/// preset, the library default of [`MatchParams`]). The fields are the command line's flags
/// (`lr_check` is `--lr-check`) with the same values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// Start from this preset.
    pub preset: Option<Preset>,
    /// Matching cost [default: sad; census with `mode` sgm].
    pub cost: Option<Cost>,
    /// Census window `WxH`, odd sides, at most 64 bits [default: 9x7].
    pub census: Option<String>,
    /// Prefilter for SAD, SSD and ZNCC [default: none].
    pub prefilter: Option<Prefilter>,
    /// Window side (dense, SGM) or block side (grid): odd, 1 to 63 [default: 9].
    pub window: Option<u32>,
    /// Smallest disparity searched [default: 0].
    pub min_disp: Option<u32>,
    /// One past the largest disparity searched [default: the caller's].
    pub max_disp: Option<u32>,
    /// Dense, grid or SGM [default: dense].
    pub mode: Option<Mode>,
    /// Texture threshold in grey levels [default: 0, off].
    pub texture: Option<f32>,
    /// Widen textureless windows up to N times the window [default: off].
    pub widen: Option<u32>,
    /// Uniqueness margin in percent [default: 0, off].
    pub uniqueness: Option<u32>,
    /// Sub-pixel fit [default: none].
    pub subpixel: Option<Subpixel>,
    /// Left-right check tolerance in pixels; negative turns it off [default: off].
    pub lr_check: Option<i32>,
    /// Remove speckles up to this many pixels; 0 turns it off [default: 0].
    pub speckle_size: Option<usize>,
    /// Largest disparity step inside a speckle region [default: 1].
    pub speckle_range: Option<f32>,
    /// Fill invalid pixels along the scanline [default: false].
    pub fill: Option<bool>,
    /// Segmentation-guided fill [default: false].
    pub segments: Option<bool>,
    /// Segmentation scale k [default: 200].
    pub seg_k: Option<u32>,
    /// Smallest segment, in 2x2-pixel blocks [default: 30].
    pub seg_min_size: Option<u32>,
    /// Plane samples from up to this many blocks outside a segment [default: 2].
    pub seg_reach: Option<u32>,
    /// Fill only segments with less than this share measured [default: 1].
    pub seg_max_measured: Option<f32>,
    /// Fewest inliers a segment's plane needs [default: 40].
    pub seg_min_inliers: Option<u32>,
    /// Smallest share of samples that must fit the plane [default: 0.9].
    pub seg_share: Option<f32>,
    /// A sample within this many pixels of the plane fits it [default: 1].
    pub seg_tolerance: Option<f32>,
    /// SGM penalty for one-disparity steps [default: 10].
    pub p1: Option<u16>,
    /// SGM penalty for larger steps [default: 120].
    pub p2: Option<u16>,
    /// SGM paths, 4 or 8 [default: 8].
    pub paths: Option<u32>,
}

impl Overrides {
    /// The parameters, with `default_max` as the end of the range when `max_disp` is not set.
    pub fn params(&self, default_max: u32) -> Result<MatchParams, MethodError> {
        let mut p = self
            .preset
            .map_or_else(MatchParams::default, Preset::params);
        if let Some(c) = self.cost {
            p.cost = c;
        }
        if let Some(c) = &self.census {
            let parsed = c
                .split_once('x')
                .and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)));
            let Some((cw, ch)) = parsed else {
                return Err(MethodError::CensusSyntax(c.clone()));
            };
            p.census = CensusWindow::new(cw, ch)?;
        }
        if let Some(f) = self.prefilter {
            p.prefilter = f;
        }
        if let Some(w) = self.window {
            p.window = Window::new(w)?;
        }
        let min = self.min_disp.unwrap_or(p.range.min());
        p.range = DisparityRange::new(min, self.max_disp.unwrap_or(default_max))?;
        if let Some(m) = self.mode {
            p.mode = m;
            // SGM's cost volume is census unless a cost is asked for.
            if p.mode == Mode::Sgm && self.cost.is_none() && self.preset.is_none() {
                p.cost = Cost::Census;
            }
        }
        let post = &mut p.post;
        if let Some(t) = self.texture {
            post.texture_threshold = t;
        }
        if let Some(n) = self.widen {
            post.widen = n;
        }
        if let Some(u) = self.uniqueness {
            post.uniqueness = u;
        }
        if let Some(s) = self.subpixel {
            post.subpixel = s;
        }
        if let Some(t) = self.lr_check {
            post.lr_check = u32::try_from(t).ok();
        }
        if self.speckle_size.is_some() || self.speckle_range.is_some() {
            let old = post.speckle.unwrap_or(Speckle {
                max_size: 0,
                max_diff: 1.0,
            });
            let size = self.speckle_size.unwrap_or(old.max_size);
            post.speckle = (size > 0).then_some(Speckle {
                max_size: size,
                max_diff: self.speckle_range.unwrap_or(old.max_diff),
            });
        }
        if let Some(f) = self.fill {
            post.fill_holes = f;
        }
        if let Some(on) = self.segments {
            post.segments = on.then(|| post.segments.unwrap_or_default());
        }
        self.segment_settings(post)?;
        let sgm = &mut p.sgm;
        if let Some(v) = self.p1 {
            sgm.p1 = v;
        }
        if let Some(v) = self.p2 {
            sgm.p2 = v;
        }
        if let Some(n) = self.paths {
            sgm.paths = match n {
                4 => Paths::Four,
                8 => Paths::Eight,
                _ => return Err(MethodError::Paths(n)),
            };
        }
        Ok(p)
    }

    /// The `seg_*` settings into the segment stage's parameters; refused while the stage is
    /// off, where they would silently do nothing.
    fn segment_settings(&self, post: &mut PostParams) -> Result<(), MethodError> {
        let given = [
            ("--seg-k", self.seg_k.is_some()),
            ("--seg-min-size", self.seg_min_size.is_some()),
            ("--seg-reach", self.seg_reach.is_some()),
            ("--seg-max-measured", self.seg_max_measured.is_some()),
            ("--seg-min-inliers", self.seg_min_inliers.is_some()),
            ("--seg-share", self.seg_share.is_some()),
            ("--seg-tolerance", self.seg_tolerance.is_some()),
        ];
        let Some(s) = &mut post.segments else {
            if let Some((flag, _)) = given.iter().find(|(_, on)| *on) {
                return Err(MethodError::SegmentsOff(flag));
            }
            return Ok(());
        };
        let set = |v: Option<u32>, field: &mut u32| *field = v.unwrap_or(*field);
        set(self.seg_k, &mut s.k);
        set(self.seg_min_size, &mut s.min_size);
        set(self.seg_reach, &mut s.reach);
        set(self.seg_min_inliers, &mut s.min_inliers);
        let setf = |v: Option<f32>, field: &mut f32| *field = v.unwrap_or(*field);
        setf(self.seg_max_measured, &mut s.max_measured);
        setf(self.seg_share, &mut s.min_share);
        setf(self.seg_tolerance, &mut s.tolerance);
        s.validate()?;
        Ok(())
    }
}

/// A short human name for a method, e.g. `dense SAD 9x9` or `SGM census 9x7 1x1 +lr+fill`.
pub fn describe(p: &MatchParams) -> String {
    let mode = match p.mode {
        Mode::Dense => "dense",
        Mode::Grid => "grid",
        Mode::Sgm => "SGM",
    };
    let cost = match p.cost {
        Cost::Sad => "SAD".to_string(),
        Cost::Ssd => "SSD".to_string(),
        Cost::Census => format!("census {}x{}", p.census.width(), p.census.height()),
        Cost::Zncc => "ZNCC".to_string(),
    };
    let n = p.window.size();
    let mut s = format!("{mode} {cost} {n}x{n}");
    let q = &p.post;
    let mut tag = |on: bool, t: &str| {
        if on {
            s.push_str(t);
        }
    };
    tag(p.prefilter == Prefilter::XSobel, " +xsobel");
    tag(q.texture_threshold > 0.0, " +texture");
    tag(q.widen > 1, " +widen");
    tag(q.uniqueness > 0, " +unique");
    tag(q.subpixel != Subpixel::None, " +subpixel");
    tag(q.lr_check.is_some(), " +lr");
    tag(q.speckle.is_some(), " +speckle");
    tag(q.segments.is_some(), " +segments");
    tag(q.fill_holes, " +fill");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_round_trip_and_refuse_with_the_names() {
        for (n, p) in Preset::NAMES {
            assert_eq!(Preset::parse(n), Ok(*p));
            assert_eq!(p.name(), *n);
        }
        let e = Cost::parse("sadd").unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid value 'sadd' for '--cost': expected one of sad, ssd, census, zncc"
        );
    }

    #[test]
    fn overrides_refuse_with_the_flags_messages() {
        let o = |f: fn(&mut Overrides)| {
            let mut o = Overrides::default();
            f(&mut o);
            o.params(64).unwrap_err().to_string()
        };
        assert_eq!(
            o(|o| o.census = Some("9y7".into())),
            "--census \"9y7\": expected WxH, e.g. 9x7"
        );
        assert_eq!(
            o(|o| o.paths = Some(6)),
            "--paths 6: SGM aggregates 4 or 8 paths"
        );
        assert_eq!(
            o(|o| o.seg_k = Some(3)),
            "--seg-k sets the segmentation-guided fill, which is off: add --segments"
        );
        assert!(o(|o| o.window = Some(8)).contains("even"));
    }

    #[test]
    fn sgm_mode_alone_means_census() {
        let o = Overrides {
            mode: Some(Mode::Sgm),
            ..Default::default()
        };
        assert_eq!(o.params(64).unwrap().cost, Cost::Census);
    }
}
