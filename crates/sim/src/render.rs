//! The stereo renderer: two rectified, level pinhole cameras, ray cast column by column.
//!
//! Every object is a vertical prism standing on the floor, so a horizontal ray per image
//! column (two per pixel, for anti-aliasing) is intersected with every footprint once;
//! then each row takes the nearest hit whose height range holds the ray's height at that
//! depth (or the top of a box lower than the cameras), else the floor (below the horizon)
//! or the background (above it, at infinity).

use crate::rng::{SplitMix64, mix64};
use crate::texture::{ColumnCache, Sampler};
use crate::world::{Pose, Shape, World};

/// The stereo camera pair: size, field of view, baseline and where it sits on the robot.
///
/// Image coordinates have pixel `(x, y)` centred at `(x, y)`; the principal point is the
/// image centre, `cx = (width - 1) / 2`, `cy = (height - 1) / 2`. The cameras are level and
/// look along the robot's heading; the right camera sits `baseline_m` to the right of the
/// left one, the pair centred on the robot's centre line `forward_m` ahead of its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraRig {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Distance between the optical centres, metres.
    pub baseline_m: f64,
    /// Height of the optical centres above the floor, metres.
    pub height_m: f64,
    /// How far ahead of the robot's centre the cameras are, metres.
    pub forward_m: f64,
}

impl Default for CameraRig {
    /// 320x240, 60 degrees, 6 cm baseline, 0.10 m above the floor, 0.08 m ahead of the centre.
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            hfov_deg: 60.0,
            baseline_m: 0.06,
            height_m: 0.10,
            forward_m: 0.08,
        }
    }
}

impl CameraRig {
    /// Focal length in pixels: `(width / 2) / tan(hfov / 2)` (277.13 for the default).
    pub fn focal_px(&self) -> f64 {
        (self.width as f64 / 2.0) / (self.hfov_deg.to_radians() / 2.0).tan()
    }

    /// Principal point x, `(width - 1) / 2`.
    pub fn cx(&self) -> f64 {
        (self.width as f64 - 1.0) / 2.0
    }

    /// Principal point y, `(height - 1) / 2`.
    pub fn cy(&self) -> f64 {
        (self.height as f64 - 1.0) / 2.0
    }

    /// `focal_px * baseline_m`: disparity in pixels is this over the depth in metres.
    pub fn fb(&self) -> f64 {
        self.focal_px() * self.baseline_m
    }

    /// The disparity of a point at `depth` metres along the optical axis.
    pub fn disparity_at(&self, depth: f64) -> f64 {
        self.fb() / depth
    }

    /// Where the left and right optical centres are for a robot at `pose`, and the unit
    /// forward and right directions.
    pub fn centres(&self, pose: &Pose) -> ([f64; 2], [f64; 2], [f64; 2], [f64; 2]) {
        let (s, c) = pose.heading.sin_cos();
        let fwd = [c, s];
        let right = [s, -c];
        let mid = [pose.x + self.forward_m * c, pose.y + self.forward_m * s];
        let hb = self.baseline_m / 2.0;
        let left_c = [mid[0] - hb * right[0], mid[1] - hb * right[1]];
        let right_c = [mid[0] + hb * right[0], mid[1] + hb * right[1]];
        (left_c, right_c, fwd, right)
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        if self.width < 8 || self.height < 8 || self.width > 4096 || self.height > 4096 {
            return Err(format!(
                "camera size {}x{} must be 8..=4096 on each side",
                self.width, self.height
            ));
        }
        if !(self.hfov_deg > 1.0 && self.hfov_deg < 170.0) {
            return Err(format!(
                "camera hfov_deg must be between 1 and 170, got {}",
                self.hfov_deg
            ));
        }
        if !(self.baseline_m > 0.0 && self.baseline_m.is_finite()) {
            return Err(format!(
                "camera baseline_m must be positive, got {}",
                self.baseline_m
            ));
        }
        if !(self.height_m > 0.0 && self.height_m.is_finite()) {
            return Err(format!(
                "camera height_m must be positive, got {}",
                self.height_m
            ));
        }
        if !self.forward_m.is_finite() {
            return Err(format!(
                "camera forward_m must be finite, got {}",
                self.forward_m
            ));
        }
        Ok(())
    }
}

/// One rendered stereo pair with the left view's true disparity.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Left image, row-major grey.
    pub left: Vec<u8>,
    /// Right image, row-major grey.
    pub right: Vec<u8>,
    /// True disparity of the left image's pixel centres, `f * B / Z`, pixels; `0.0` where
    /// the ray hits nothing (the background is at infinity).
    pub disparity: Vec<f32>,
}

#[derive(Debug, Clone, Copy)]
struct Edge {
    a: [f32; 2],
    dir: [f32; 2],
    normal: [f32; 2],
    u0: f32,
    shade: f32,
}

#[derive(Debug, Clone)]
enum Prepared {
    Poly { edges: Vec<Edge> },
    Circle { c: [f32; 2], r: f32 },
}

#[derive(Debug, Clone)]
struct Object {
    shape: Prepared,
    height: f32,
    texture: Sampler,
}

#[derive(Debug, Clone, Copy)]
struct Hit {
    t_in: f32,
    t_out: f32,
    u: f32,
    shade: f32,
    /// Cosine between the ray and the face normal, for the texture footprint.
    cos: f32,
    top: f32,
    obj: u32,
    /// Which face of the object (the polygon edge; `u32::MAX` for a cylinder).
    face: u32,
}

#[derive(Clone, Copy)]
enum Surface {
    Face(usize),
    Cap(usize, f32),
    Floor(f32),
    Background,
}

/// Renders one world; holds the world's footprints prepared for ray casting and scratch
/// buffers, so rendering a frame allocates only the output images.
#[derive(Debug, Clone)]
pub struct Renderer {
    rig: CameraRig,
    objects: Vec<Object>,
    floor: Sampler,
    background: Sampler,
    ambient: f32,
    light_h: [f32; 2],
    floor_shade: f32,
    right_gain: f32,
    right_offset: f32,
    noise_sigma: f32,
    hits: Vec<Hit>,
    hits1: Vec<Hit>,
    row_s: Vec<f32>,
}

const BACKGROUND_RADIUS: f32 = 10.0;

impl Renderer {
    /// Prepares `world` for a camera pair `rig` (assumed valid).
    pub fn new(world: &World, rig: CameraRig) -> Self {
        let l = world.light;
        let (az, el) = (l.azimuth_deg.to_radians(), l.elevation_deg.to_radians());
        let light_h = [
            (l.directional * el.cos() * az.cos()) as f32,
            (l.directional * el.cos() * az.sin()) as f32,
        ];
        let ambient = l.ambient as f32;
        let floor_shade = (l.ambient + l.directional * el.sin()) as f32;
        let objects = world
            .obstacles()
            .iter()
            .map(|o| {
                let shape = match &o.shape {
                    Shape::Circle { center, radius } => Prepared::Circle {
                        c: [center[0] as f32, center[1] as f32],
                        r: *radius as f32,
                    },
                    Shape::Polygon(c) => {
                        let mut u0 = 0.0f32;
                        let edges = (0..c.len())
                            .map(|i| {
                                let a = c[i];
                                let b = c[(i + 1) % c.len()];
                                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                                let len = ex.hypot(ey);
                                let dir = [(ex / len) as f32, (ey / len) as f32];
                                let normal = [dir[1], -dir[0]];
                                let lambert =
                                    (normal[0] * light_h[0] + normal[1] * light_h[1]).max(0.0);
                                let e = Edge {
                                    a: [a[0] as f32, a[1] as f32],
                                    dir,
                                    normal,
                                    u0,
                                    shade: ambient + lambert,
                                };
                                u0 += len as f32;
                                e
                            })
                            .collect();
                        Prepared::Poly { edges }
                    }
                };
                Object {
                    shape,
                    height: o.height as f32,
                    texture: Sampler::new(o.texture),
                }
            })
            .collect();
        let f = rig.focal_px() as f32;
        let cy = rig.cy() as f32;
        Self {
            rig,
            objects,
            floor: Sampler::new(world.floor),
            background: Sampler::new(world.background),
            ambient,
            light_h,
            floor_shade,
            right_gain: world.cameras.right_gain as f32,
            right_offset: world.cameras.right_offset as f32,
            noise_sigma: world.cameras.noise_sigma as f32,
            hits: Vec::with_capacity(64),
            hits1: Vec::with_capacity(64),
            row_s: (0..rig.height).map(|y| (y as f32 - cy) / f).collect(),
        }
    }

    /// The camera pair.
    pub fn rig(&self) -> &CameraRig {
        &self.rig
    }

    /// Renders both views and the left view's true disparity for a robot at `pose`;
    /// `noise_seed` seeds the sensor noise.
    pub fn render(&mut self, pose: &Pose, noise_seed: u64) -> Rendered {
        let (w, h) = (self.rig.width, self.rig.height);
        let (lc, rc, fwd, right) = self.rig.centres(pose);
        let mut left = vec![0u8; w * h];
        let mut rimg = vec![0u8; w * h];
        let mut disparity = vec![0f32; w * h];
        let mut acc = vec![0f32; w * h];
        self.view(lc, fwd, right, &mut acc, Some(&mut disparity));
        self.finish(&acc, &mut left, 1.0, 0.0, mix64(noise_seed ^ 0x1EF7));
        acc.iter_mut().for_each(|v| *v = 0.0);
        self.view(rc, fwd, right, &mut acc, None);
        let (g, o) = (self.right_gain, self.right_offset);
        self.finish(&acc, &mut rimg, g, o, mix64(noise_seed ^ 0x0021_76D7));
        Rendered {
            width: w,
            height: h,
            left,
            right: rimg,
            disparity,
        }
    }

    /// Applies gain, offset and noise to the column-major `acc` into the row-major `out`.
    fn finish(&self, acc: &[f32], out: &mut [u8], gain: f32, offset: f32, seed: u64) {
        let (w, h) = (self.rig.width, self.rig.height);
        let sigma = self.noise_sigma;
        if sigma > 0.0 {
            let mut rng = SplitMix64::new(seed);
            for y in 0..h {
                for x in 0..w {
                    let v = gain * acc[x * h + y] + offset + sigma * rng.next_normal_approx();
                    out[y * w + x] = (v.clamp(0.0, 255.0) + 0.5) as u8;
                }
            }
        } else {
            for y in 0..h {
                for x in 0..w {
                    out[y * w + x] =
                        ((gain * acc[x * h + y] + offset).clamp(0.0, 255.0) + 0.5) as u8;
                }
            }
        }
    }

    fn view(
        &mut self,
        centre: [f64; 2],
        fwd: [f64; 2],
        right: [f64; 2],
        acc: &mut [f32],
        mut disparity: Option<&mut [f32]>,
    ) {
        let (w, h) = (self.rig.width, self.rig.height);
        let f = self.rig.focal_px() as f32;
        let cx = self.rig.cx() as f32;
        let cam_h = self.rig.height_m as f32;
        let fb = self.rig.fb() as f32;
        let c = [centre[0] as f32, centre[1] as f32];
        let fwd = [fwd[0] as f32, fwd[1] as f32];
        let right = [right[0] as f32, right[1] as f32];
        let inv_f = 1.0 / f;
        let mut hits0 = std::mem::take(&mut self.hits);
        let mut hits1 = std::mem::take(&mut self.hits1);
        let ray = |off: f32| {
            let a = (off - cx) * inv_f;
            let d = [fwd[0] + a * right[0], fwd[1] + a * right[1]];
            Ray {
                d,
                dl: (1.0 + a * a).sqrt(),
                az: d[1].atan2(d[0]),
            }
        };
        let mut cache = ColumnCache::default();
        for x in 0..w {
            let col = &mut acc[x * h..(x + 1) * h];
            // Two rays per pixel, a quarter pixel either side of its centre.
            let r0 = ray(x as f32 - 0.25);
            let r1 = ray(x as f32 + 0.25);
            cast(
                &self.objects,
                self.ambient,
                self.light_h,
                c,
                r0.d,
                &mut hits0,
            );
            cast(
                &self.objects,
                self.ambient,
                self.light_h,
                c,
                r1.d,
                &mut hits1,
            );
            for (y, out) in col.iter_mut().enumerate() {
                let s = self.row_s[y];
                let s0 = surface(&hits0, cam_h, s);
                let s1 = surface(&hits1, cam_h, s);
                *out = match (s0, s1) {
                    // Both rays on one surface: one texture sample at the pixel centre,
                    // filtered over the whole pixel.
                    (Surface::Face(i), Surface::Face(j))
                        if hits0[i].obj == hits1[j].obj && hits0[i].face == hits1[j].face =>
                    {
                        let (a, b) = (&hits0[i], &hits1[j]);
                        let t = 0.5 * (a.t_in + b.t_in);
                        let o = &self.objects[a.obj as usize];
                        let wv = t * inv_f;
                        let wu = wv * r0.dl / (0.5 * (a.cos + b.cos)).max(0.2);
                        o.texture.sample_column(
                            &mut cache,
                            (a.obj, a.face),
                            0.5 * (a.u + b.u),
                            cam_h - t * s,
                            (wu * wv).sqrt(),
                        ) * 0.5
                            * (a.shade + b.shade)
                    }
                    (Surface::Floor(z), Surface::Floor(_)) => {
                        let dm = [0.5 * (r0.d[0] + r1.d[0]), 0.5 * (r0.d[1] + r1.d[1])];
                        self.floor_grey(c, dm, r0.dl, z, inv_f, cam_h, 1.0)
                    }
                    (Surface::Background, Surface::Background) => {
                        self.background_grey(0.5 * (r0.az + r1.az), s, inv_f)
                    }
                    (s0, s1) => {
                        0.5 * (self.grey(&hits0, s0, c, &r0, s, inv_f, cam_h)
                            + self.grey(&hits1, s1, c, &r1, s, inv_f, cam_h))
                    }
                };
            }
            if let Some(disp) = disparity.as_deref_mut() {
                let r = ray(x as f32);
                cast(
                    &self.objects,
                    self.ambient,
                    self.light_h,
                    c,
                    r.d,
                    &mut hits0,
                );
                for y in 0..h {
                    let z = match surface(&hits0, cam_h, self.row_s[y]) {
                        Surface::Face(i) => hits0[i].t_in,
                        Surface::Cap(_, z) | Surface::Floor(z) => z,
                        Surface::Background => f32::INFINITY,
                    };
                    disp[y * w + x] = if z.is_finite() { fb / z } else { 0.0 };
                }
            }
        }
        self.hits = hits0;
        self.hits1 = hits1;
    }

    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn floor_grey(
        &self,
        c: [f32; 2],
        d: [f32; 2],
        dl: f32,
        z: f32,
        inv_f: f32,
        cam_h: f32,
        px: f32,
    ) -> f32 {
        let p = [c[0] + z * d[0], c[1] + z * d[1]];
        let wl = px * z * dl * inv_f;
        let wd = z * z * inv_f / cam_h;
        self.floor.sample(p[0], p[1], (wl * wd).sqrt()) * self.floor_shade
    }

    #[inline]
    fn background_grey(&self, az: f32, s: f32, inv_f: f32) -> f32 {
        self.background.sample(
            az * BACKGROUND_RADIUS,
            -s * BACKGROUND_RADIUS,
            BACKGROUND_RADIUS * inv_f,
        )
    }

    /// The grey level one ray (half a pixel wide) sees.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn grey(
        &self,
        hits: &[Hit],
        surf: Surface,
        c: [f32; 2],
        r: &Ray,
        s: f32,
        inv_f: f32,
        cam_h: f32,
    ) -> f32 {
        match surf {
            Surface::Face(i) => {
                let hit = &hits[i];
                let o = &self.objects[hit.obj as usize];
                let wv = hit.t_in * inv_f;
                let wu = 0.5 * wv * r.dl / hit.cos.max(0.2);
                let v = cam_h - hit.t_in * s;
                o.texture.sample(hit.u, v, (wu * wv).sqrt()) * hit.shade
            }
            Surface::Cap(i, z) => {
                let o = &self.objects[hits[i].obj as usize];
                let p = [c[0] + z * r.d[0], c[1] + z * r.d[1]];
                o.texture.sample(p[0], p[1], z * inv_f) * self.floor_shade
            }
            Surface::Floor(z) => self.floor_grey(c, r.d, r.dl, z, inv_f, cam_h, 0.5),
            Surface::Background => self.background_grey(r.az, s, inv_f),
        }
    }
}

/// One column's horizontal ray: direction (forward + a * right, so that the ray parameter
/// is the depth), its length, and its azimuth.
struct Ray {
    d: [f32; 2],
    dl: f32,
    az: f32,
}

/// What a ray with the hits `hits` meets at the row with slope `s` (metres down per metre
/// of depth).
#[inline]
fn surface(hits: &[Hit], cam_h: f32, s: f32) -> Surface {
    for (i, hit) in hits.iter().enumerate() {
        let z_in = cam_h - hit.t_in * s;
        if z_in < 0.0 {
            // The floor comes first; farther hits are lower still.
            break;
        }
        let top = hit.top;
        if z_in <= top {
            return Surface::Face(i);
        }
        if s > 0.0 && cam_h - hit.t_out * s <= top {
            return Surface::Cap(i, (cam_h - top) / s);
        }
    }
    if s > 0.0 {
        Surface::Floor(cam_h / s)
    } else {
        Surface::Background
    }
}

fn cast(
    objects: &[Object],
    ambient: f32,
    light_h: [f32; 2],
    c: [f32; 2],
    d: [f32; 2],
    hits: &mut Vec<Hit>,
) {
    hits.clear();
    for (k, o) in objects.iter().enumerate() {
        match &o.shape {
            Prepared::Poly { edges } => {
                let mut t_in = f32::NEG_INFINITY;
                let mut t_out = f32::INFINITY;
                let mut enter = 0usize;
                let mut miss = false;
                for (i, e) in edges.iter().enumerate() {
                    let num = e.normal[0] * (e.a[0] - c[0]) + e.normal[1] * (e.a[1] - c[1]);
                    let den = e.normal[0] * d[0] + e.normal[1] * d[1];
                    if den.abs() < 1e-12 {
                        if num < 0.0 {
                            miss = true;
                            break;
                        }
                    } else {
                        let t = num / den;
                        if den < 0.0 {
                            if t > t_in {
                                t_in = t;
                                enter = i;
                            }
                        } else if t < t_out {
                            t_out = t;
                        }
                    }
                    if t_in > t_out {
                        miss = true;
                        break;
                    }
                }
                if miss || t_in <= 1e-4 || t_in > t_out {
                    continue;
                }
                let e = &edges[enter];
                let p = [c[0] + t_in * d[0], c[1] + t_in * d[1]];
                let u = e.u0 + (p[0] - e.a[0]) * e.dir[0] + (p[1] - e.a[1]) * e.dir[1];
                let dl = (d[0] * d[0] + d[1] * d[1]).sqrt();
                let cos = -(e.normal[0] * d[0] + e.normal[1] * d[1]) / dl;
                hits.push(Hit {
                    t_in,
                    t_out,
                    u,
                    shade: e.shade,
                    cos,
                    top: o.height,
                    obj: k as u32,
                    face: enter as u32,
                });
            }
            Prepared::Circle { c: cc, r } => {
                let (ox, oy) = (c[0] - cc[0], c[1] - cc[1]);
                let a = d[0] * d[0] + d[1] * d[1];
                let b = d[0] * ox + d[1] * oy;
                let q = ox * ox + oy * oy - r * r;
                let disc = b * b - a * q;
                if disc <= 0.0 {
                    continue;
                }
                let sq = disc.sqrt();
                let t_in = (-b - sq) / a;
                let t_out = (-b + sq) / a;
                if t_in <= 1e-4 {
                    continue;
                }
                let n = [(ox + t_in * d[0]) / r, (oy + t_in * d[1]) / r];
                let lambert = (n[0] * light_h[0] + n[1] * light_h[1]).max(0.0);
                let cos = -(n[0] * d[0] + n[1] * d[1]) / a.sqrt();
                hits.push(Hit {
                    t_in,
                    t_out,
                    u: n[1].atan2(n[0]) * r,
                    shade: ambient + lambert,
                    cos,
                    top: o.height,
                    obj: k as u32,
                    face: u32::MAX,
                });
            }
        }
    }
    hits.sort_unstable_by(|a, b| {
        a.t_in
            .partial_cmp(&b.t_in)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
}
