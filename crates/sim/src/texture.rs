//! Surface textures, fixed in world coordinates so that both cameras see the same surface.
//!
//! A texture is a function of two surface coordinates `(u, v)` in metres: on a vertical
//! face `u` is the arc length along the footprint's outline and `v` the height above the
//! floor; on the floor (and the tops of low boxes) `(u, v)` is the world `(x, y)`.
//! Sampling takes a footprint (the size of a pixel on the surface, in metres) and
//! band-limits the texture to it, so distant stripes turn grey instead of aliasing.

use std::sync::OnceLock;

use crate::rng::{SplitMix64, mix64};

/// Which way stripes run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Orientation {
    /// Vertical stripes: the grey level changes along `u` (along a wall).
    Vertical,
    /// Horizontal stripes: the grey level changes along `v` (with height).
    Horizontal,
}

/// A validated surface texture. Grey levels are 0..=255 before lighting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Texture {
    /// Smooth fractal value noise (up to six octaves, band-limited to the pixel footprint) with its coarsest lattice spacing `scale` metres.
    Noise {
        /// Lattice spacing of the coarsest octave, metres.
        scale: f32,
        /// 0..=1: amplitude as a fraction of 127 grey levels.
        contrast: f32,
        /// Mean grey level.
        mean: f32,
        /// Which noise pattern (different seeds give unrelated patterns).
        seed: u64,
    },
    /// A square wave: half a period `levels[0]`, half `levels[1]`.
    Stripes {
        /// Period in metres.
        period: f32,
        /// Vertical (changes along the surface) or horizontal (changes with height).
        orientation: Orientation,
        /// The two grey levels.
        levels: [f32; 2],
    },
    /// A checkerboard of `size`-metre squares.
    Checker {
        /// Side of one square, metres.
        size: f32,
        /// The two grey levels.
        levels: [f32; 2],
    },
    /// One grey level: a textureless surface.
    Plain {
        /// The grey level.
        level: f32,
    },
}

/// Noise octaves at most (each half the lattice spacing of the one before); finer ones are
/// dropped once a lattice cell is smaller than two footprints.
const OCTAVES: i64 = 6;
const TABLE_BITS: u32 = 8;
const TABLE_SIZE: usize = 1 << TABLE_BITS;
const TABLE_MASK: i64 = TABLE_SIZE as i64 - 1;

/// Random lattice values in `[-1, 1]`, shared by every noise texture (each offsets into it
/// by its seed), so value noise is table look-ups rather than hashing.
fn table() -> &'static Table {
    static TABLE: OnceLock<Box<Table>> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut r = SplitMix64::new(0x5EED_7AB1E);
        let v: Vec<f32> = (0..TABLE_LEN)
            .map(|_| (r.next_f64() * 2.0 - 1.0) as f32)
            .collect();
        v.into_boxed_slice().try_into().expect("TABLE_LEN values")
    })
}

const TABLE_LEN: usize = TABLE_SIZE * TABLE_SIZE;
type Table = [f32; TABLE_LEN];

/// Heap bytes of the lattice table (allocated once per process, on the first texture).
pub(crate) const TABLE_BYTES: u64 = (TABLE_LEN * std::mem::size_of::<f32>()) as u64;

/// A table entry; the mask lets the compiler drop the bounds check.
#[inline(always)]
fn at(t: &Table, i: usize) -> f32 {
    t[i & (TABLE_LEN - 1)]
}

/// `floor` without a libm call (the baseline x86-64 target has no rounding instruction);
/// exact for |x| < 2^31.
#[inline]
fn ffloor(x: f32) -> f32 {
    let i = x as i32 as f32;
    if i > x { i - 1.0 } else { i }
}

#[inline]
fn smooth(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// Value noise in about `[-1, 1]` at lattice coordinates `(x, y)`.
#[inline]
fn value_noise(t: &Table, x: f32, y: f32, ox: i64, oy: i64) -> f32 {
    let fx = ffloor(x);
    let fy = ffloor(y);
    let (tx, ty) = (smooth(x - fx), smooth(y - fy));
    let ix = fx as i64 + ox;
    let iy = fy as i64 + oy;
    let x0 = (ix & TABLE_MASK) as usize;
    let x1 = ((ix + 1) & TABLE_MASK) as usize;
    let y0 = ((iy & TABLE_MASK) as usize) << TABLE_BITS;
    let y1 = (((iy + 1) & TABLE_MASK) as usize) << TABLE_BITS;
    let (a0, a1) = (at(t, y0 + x0), at(t, y0 + x1));
    let (b0, b1) = (at(t, y1 + x0), at(t, y1 + x1));
    let a = a0 + (a1 - a0) * tx;
    let b = b0 + (b1 - b0) * tx;
    a + (b - a) * ty
}

/// The integral from 0 to `x` of the unit square wave of period 1 (+1 on the first half,
/// -1 on the second).
#[inline]
fn square_integral(x: f32) -> f32 {
    let f = x - ffloor(x);
    if f < 0.5 { f } else { 1.0 - f }
}

/// The unit square wave of period 1 averaged over `[x - w/2, x + w/2]`, in `[-1, 1]`.
#[inline]
fn square_avg(x: f32, w: f32) -> f32 {
    if w < 1e-3 {
        if x - ffloor(x) < 0.5 { 1.0 } else { -1.0 }
    } else {
        (square_integral(x + 0.5 * w) - square_integral(x - 0.5 * w)) / w
    }
}

/// A texture with its noise offsets worked out once, for the renderer's inner loop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sampler {
    texture: Texture,
    table: &'static Table,
    ox: i64,
    oy: i64,
}

impl Sampler {
    pub(crate) fn new(texture: Texture) -> Self {
        let h = match texture {
            Texture::Noise { seed, .. } => mix64(seed),
            _ => 0,
        };
        Self {
            texture,
            table: table(),
            ox: (h & 0xFFFF) as i64,
            oy: ((h >> 16) & 0xFFFF) as i64,
        }
    }

    #[inline]
    pub(crate) fn sample(&self, u: f32, v: f32, w: f32) -> f32 {
        match self.texture {
            Texture::Noise {
                scale,
                contrast,
                mean,
                ..
            } => {
                let t = self.table;
                let mut sum = 0.0;
                let mut spacing = scale;
                let mut amp = 0.6;
                let inv_w = 1.0 / w.max(1e-6);
                let (mut ox, mut oy) = (self.ox, self.oy);
                for _ in 0..OCTAVES {
                    // Full weight while a lattice cell spans two pixels or more, fading to
                    // nothing at one pixel per cell.
                    let weight = (spacing * inv_w - 1.0).clamp(0.0, 1.0);
                    if weight <= 0.0 {
                        break;
                    }
                    let inv = 1.0 / spacing;
                    sum += amp * weight * value_noise(t, u * inv, v * inv, ox, oy);
                    spacing *= 0.5;
                    amp *= 0.55;
                    ox += 97;
                    oy += 31;
                }
                // The octave amplitudes add to about 1.3; value noise rarely reaches its
                // extremes, so scale up a little to make `contrast` mean roughly "fraction of
                // the range".
                mean + 127.0 * contrast * 1.4 * sum
            }
            other => other.sample(u, v, w),
        }
    }

    /// [`Sampler::sample`] for a run of samples down one image column on one vertical face:
    /// `u` stays the same while `v` changes, so each octave's interpolation along `u` is
    /// kept in `cache` (keyed by `key` and `u`) and reused until the lattice row changes.
    /// Gives exactly the same values as `sample`.
    #[inline]
    pub(crate) fn sample_column(
        &self,
        cache: &mut ColumnCache,
        key: (u32, u32),
        u: f32,
        v: f32,
        w: f32,
    ) -> f32 {
        let Texture::Noise {
            scale,
            contrast,
            mean,
            ..
        } = self.texture
        else {
            return self.sample(u, v, w);
        };
        let key = (key.0, key.1, u.to_bits());
        if cache.key != key {
            cache.key = key;
            cache.octaves = [OctaveCache::EMPTY; OCTAVES as usize];
        }
        let t = self.table;
        let mut sum = 0.0;
        let mut spacing = scale;
        let mut amp = 0.6;
        let inv_w = 1.0 / w.max(1e-6);
        let (mut ox, mut oy) = (self.ox, self.oy);
        for oc in cache.octaves.iter_mut() {
            let weight = (spacing * inv_w - 1.0).clamp(0.0, 1.0);
            if weight <= 0.0 {
                break;
            }
            let inv = 1.0 / spacing;
            let (x, y) = (u * inv, v * inv);
            if !oc.x_valid {
                let fx = ffloor(x);
                let ix = fx as i64 + ox;
                oc.x0 = (ix & TABLE_MASK) as usize;
                oc.x1 = ((ix + 1) & TABLE_MASK) as usize;
                oc.tx = smooth(x - fx);
                oc.x_valid = true;
                oc.iy = i64::MIN;
            }
            let fy = ffloor(y);
            let iy = fy as i64 + oy;
            if iy != oc.iy {
                oc.iy = iy;
                let y0 = ((iy & TABLE_MASK) as usize) << TABLE_BITS;
                let y1 = (((iy + 1) & TABLE_MASK) as usize) << TABLE_BITS;
                let (a0, a1) = (at(t, y0 + oc.x0), at(t, y0 + oc.x1));
                let (b0, b1) = (at(t, y1 + oc.x0), at(t, y1 + oc.x1));
                oc.a = a0 + (a1 - a0) * oc.tx;
                oc.b = b0 + (b1 - b0) * oc.tx;
            }
            let ty = smooth(y - fy);
            sum += amp * weight * (oc.a + (oc.b - oc.a) * ty);
            spacing *= 0.5;
            amp *= 0.55;
            ox += 97;
            oy += 31;
        }
        mean + 127.0 * contrast * 1.4 * sum
    }
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct OctaveCache {
    x_valid: bool,
    x0: usize,
    x1: usize,
    tx: f32,
    iy: i64,
    a: f32,
    b: f32,
}

impl OctaveCache {
    const EMPTY: OctaveCache = OctaveCache {
        x_valid: false,
        x0: 0,
        x1: 0,
        tx: 0.0,
        iy: i64::MIN,
        a: 0.0,
        b: 0.0,
    };
}

/// What [`Sampler::sample_column`] keeps between rows.
#[derive(Debug, Clone)]
pub(crate) struct ColumnCache {
    key: (u32, u32, u32),
    octaves: [OctaveCache; OCTAVES as usize],
}

impl Default for ColumnCache {
    fn default() -> Self {
        Self {
            key: (u32::MAX, u32::MAX, u32::MAX),
            octaves: [OctaveCache::EMPTY; OCTAVES as usize],
        }
    }
}

impl Texture {
    /// The grey level (0..=255, before lighting) at surface coordinates `(u, v)` metres,
    /// band-limited to a footprint of `w` metres.
    #[inline]
    pub fn sample(&self, u: f32, v: f32, w: f32) -> f32 {
        match *self {
            Texture::Plain { level } => level,
            Texture::Noise { .. } => Sampler::new(*self).sample(u, v, w),
            Texture::Stripes {
                period,
                orientation,
                levels,
            } => {
                let x = match orientation {
                    Orientation::Vertical => u,
                    Orientation::Horizontal => v,
                };
                let q = square_avg(x / period, w / period);
                let a = 0.5 * (1.0 + q);
                levels[0] * a + levels[1] * (1.0 - a)
            }
            Texture::Checker { size, levels } => {
                let p = 2.0 * size;
                let q = square_avg(u / p, w / p) * square_avg(v / p, w / p);
                let a = 0.5 * (1.0 + q);
                levels[0] * a + levels[1] * (1.0 - a)
            }
        }
    }

    /// The mean grey level, for maps and far-away surfaces.
    pub fn mean(&self) -> f32 {
        match *self {
            Texture::Plain { level } => level,
            Texture::Noise { mean, .. } => mean,
            Texture::Stripes { levels, .. } | Texture::Checker { levels, .. } => {
                0.5 * (levels[0] + levels[1])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stripes_point_sample_and_blur() {
        let t = Texture::Stripes {
            period: 0.2,
            orientation: Orientation::Vertical,
            levels: [0.0, 200.0],
        };
        assert_eq!(t.sample(0.05, 0.3, 0.0), 0.0);
        assert_eq!(t.sample(0.15, 0.3, 0.0), 200.0);
        // A footprint of a whole period averages to the mean.
        assert!((t.sample(0.05, 0.3, 0.2) - 100.0).abs() < 1e-3);
        let h = Texture::Stripes {
            period: 0.2,
            orientation: Orientation::Horizontal,
            levels: [0.0, 200.0],
        };
        assert_eq!(h.sample(0.15, 0.05, 0.0), 0.0);
    }

    #[test]
    fn checker_and_noise() {
        let c = Texture::Checker {
            size: 0.1,
            levels: [10.0, 250.0],
        };
        assert_eq!(c.sample(0.05, 0.05, 0.0), 10.0);
        assert_eq!(c.sample(0.15, 0.05, 0.0), 250.0);
        assert_eq!(c.sample(0.15, 0.15, 0.0), 10.0);
        let n = Texture::Noise {
            scale: 0.1,
            contrast: 0.5,
            mean: 128.0,
            seed: 3,
        };
        let vals: Vec<f32> = (0..200)
            .map(|i| n.sample(i as f32 * 0.037, 0.3, 0.001))
            .collect();
        let mean = vals.iter().sum::<f32>() / vals.len() as f32;
        let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / vals.len() as f32;
        assert!((mean - 128.0).abs() < 15.0, "{mean}");
        assert!(var.sqrt() > 10.0, "{}", var.sqrt());
        // Deterministic, and a different seed is a different pattern.
        assert_eq!(n.sample(1.234, 0.5, 0.001), n.sample(1.234, 0.5, 0.001));
        let m = Texture::Noise {
            scale: 0.1,
            contrast: 0.5,
            mean: 128.0,
            seed: 4,
        };
        assert_ne!(n.sample(1.234, 0.5, 0.001), m.sample(1.234, 0.5, 0.001));
    }
}

#[cfg(test)]
mod column_tests {
    use super::*;

    #[test]
    fn column_sampling_matches_plain_sampling() {
        let s = Sampler::new(Texture::Noise {
            scale: 0.08,
            contrast: 0.6,
            mean: 128.0,
            seed: 11,
        });
        let mut cache = ColumnCache::default();
        for (k, &u) in [0.1f32, 0.1, 2.37, 5.0, 2.37].iter().enumerate() {
            for row in 0..240 {
                let v = 1.0 - row as f32 * 0.004;
                let w = 0.0005 * (1 + k) as f32;
                let a = s.sample(u, v, w);
                let b = s.sample_column(&mut cache, (k as u32 % 2, 0), u, v, w);
                assert_eq!(a, b, "u {u} v {v}");
            }
        }
    }
}
