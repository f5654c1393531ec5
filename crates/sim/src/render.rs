//! The stereo renderer: two rectified, level pinhole cameras, ray cast column by column.
//!
//! Every object is a vertical prism standing on the floor, so a horizontal ray per image
//! column (two per pixel, for anti-aliasing) is intersected with the footprints once;
//! then each row takes the nearest hit whose height range holds the ray's height at that
//! depth (or the top of a box lower than the cameras), else the floor (below the horizon)
//! or the background (above it, at infinity).
//!
//! A ray does not test every footprint: it walks the world's grid of footprints
//! (`crate::grid`) nearest cell first and stops once the hits found so far settle every
//! row, that is once no farther hit could change what any row sees (a row below the
//! horizon settles at a hit it meets or passes under, or where it reaches the floor; a row
//! above it at a hit it meets, or once it is above the tallest object). So a frame's cost
//! follows what is in view, not the object count. [`Renderer::render_reference`] tests
//! every footprint on every ray, as the renderer always did; the two give the same frames,
//! bit for bit.

use crate::grid::Grid;
use crate::rng::{SplitMix64, mix64};
use crate::sim::SimError;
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

    /// The rig as the obstacle memory and the floor detector model a camera (the loop's
    /// view of it: `sim` builds them from this).
    pub fn geometry(&self) -> avoid::memory::CameraGeometry {
        avoid::memory::CameraGeometry {
            focal_px: self.focal_px() as f32,
            cx: self.cx() as f32,
            cy: self.cy() as f32,
            baseline_m: self.baseline_m as f32,
            height_m: self.height_m as f32,
        }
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

/// What rays are cast against: the footprints prepared for ray casting, their grid, and
/// what deciding that a ray's hits settle every row needs.
#[derive(Debug, Clone)]
struct Scene {
    objects: Vec<Object>,
    grid: Grid,
    ambient: f32,
    light_h: [f32; 2],
    cam_h: f32,
    /// Each row's slope, metres down per metre of depth (top row first, ascending).
    row_s: Vec<f32>,
    /// Rows `0..above` look level or up (slope `<= 0`).
    above: usize,
    /// The tallest object's height.
    top_max: f32,
}

/// Per-ray bookkeeping for [`Scene::cast`]: which objects this ray has tested (an object
/// is listed in every cell it overlaps), and the hits not yet known to be the nearest.
#[derive(Debug, Clone, Default)]
struct Marks {
    /// `stamp[k] == now`: object `k` was tested for this ray.
    stamp: Vec<u32>,
    now: u32,
    pending: Vec<u32>,
    /// Objects tested, over all rays (to show that a ray's cost does not grow with the
    /// object count).
    #[cfg(test)]
    tested: u64,
}

impl Marks {
    /// Starts a new ray.
    fn next(&mut self) -> u32 {
        self.now = self.now.wrapping_add(1);
        if self.now == 0 {
            self.stamp.fill(0);
            self.now = 1;
        }
        self.pending.clear();
        self.now
    }
}

/// Renders one world; holds the world's footprints prepared for ray casting and scratch
/// buffers, so rendering a frame allocates only the output images.
#[derive(Debug, Clone)]
pub struct Renderer {
    rig: CameraRig,
    scene: Scene,
    floor: Sampler,
    background: Sampler,
    floor_shade: f32,
    right_gain: f32,
    right_offset: f32,
    noise_sigma: f32,
    hits: Vec<Hit>,
    hits1: Vec<Hit>,
    marks: Marks,
    /// One view's grey levels, column-major, before gain, offset and noise.
    acc: Vec<f32>,
}

const BACKGROUND_RADIUS: f32 = 10.0;

/// Hit buffers start with room for this many; a ray with more grows its buffer for good.
const HITS_CAPACITY: usize = 64;

/// A vector of `n` copies of `v`, or the error saying what could not be allocated.
fn try_filled<T: Clone>(n: usize, v: T, what: &'static str) -> Result<Vec<T>, SimError> {
    let mut out = Vec::new();
    reserve(&mut out, n, what)?;
    out.resize(n, v);
    Ok(out)
}

fn reserve<T>(v: &mut Vec<T>, n: usize, what: &'static str) -> Result<(), SimError> {
    v.try_reserve_exact(n).map_err(|_| SimError::OutOfMemory {
        what,
        bytes: (n as u64).saturating_mul(std::mem::size_of::<T>() as u64),
    })
}

impl Renderer {
    /// Heap bytes, at most, a renderer for `world` and `rig` holds: the prepared objects,
    /// the grid, the marks, one view's buffer, and the hit buffers grown (by doubling) to
    /// hold every object's hit, the most a ray can have.
    pub(crate) fn heap_bytes(world: &World, rig: &CameraRig) -> u64 {
        use std::mem::size_of;
        let objects = world.obstacles();
        let edges: usize = objects
            .iter()
            .map(|o| match &o.shape {
                Shape::Polygon(c) => c.len() * size_of::<Edge>(),
                Shape::Circle { .. } => 0,
            })
            .sum();
        let n = objects.len();
        let pixels = (rig.width * rig.height) as u64;
        // Per object: the prepared object, its stamp and (pending, grown) up to two indices.
        (n * (size_of::<Object>() + 3 * size_of::<u32>()) + edges) as u64
            + world.grid().heap_bytes()
            + 2 * ((2 * n).max(HITS_CAPACITY) * size_of::<Hit>()) as u64
            + (rig.height * size_of::<f32>()) as u64
            + pixels * size_of::<f32>() as u64
    }

    /// Prepares `world` for a camera pair `rig`; fails if `rig` is out of range
    /// ([`SimError::Config`]) or its buffers cannot be allocated.
    pub fn new(world: &World, rig: CameraRig) -> Result<Self, SimError> {
        rig.validate().map_err(SimError::Config)?;
        let l = world.light;
        let (az, el) = (l.azimuth_deg.to_radians(), l.elevation_deg.to_radians());
        let light_h = [
            (l.directional * el.cos() * az.cos()) as f32,
            (l.directional * el.cos() * az.sin()) as f32,
        ];
        let ambient = l.ambient as f32;
        let floor_shade = (l.ambient + l.directional * el.sin()) as f32;
        let mut objects = Vec::new();
        reserve(&mut objects, world.obstacles().len(), "renderer's objects")?;
        objects.extend(world.obstacles().iter().map(|o| {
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
        }));
        let f = rig.focal_px() as f32;
        let cy = rig.cy() as f32;
        let row_s: Vec<f32> = (0..rig.height).map(|y| (y as f32 - cy) / f).collect();
        let top_max = objects.iter().fold(0.0f32, |m, o| m.max(o.height));
        let scene = Scene {
            grid: world.grid().clone(),
            ambient,
            light_h,
            cam_h: rig.height_m as f32,
            above: row_s.partition_point(|&s| s <= 0.0),
            row_s,
            top_max,
            objects,
        };
        let marks = Marks {
            stamp: try_filled(scene.objects.len(), 0, "renderer's marks")?,
            ..Marks::default()
        };
        Ok(Self {
            rig,
            scene,
            floor: Sampler::new(world.floor),
            background: Sampler::new(world.background),
            floor_shade,
            right_gain: world.cameras.right_gain as f32,
            right_offset: world.cameras.right_offset as f32,
            noise_sigma: world.cameras.noise_sigma as f32,
            hits: Vec::with_capacity(HITS_CAPACITY),
            hits1: Vec::with_capacity(HITS_CAPACITY),
            marks,
            acc: try_filled(rig.width * rig.height, 0.0, "renderer's view buffer")?,
        })
    }

    /// The camera pair.
    pub fn rig(&self) -> &CameraRig {
        &self.rig
    }

    /// Renders both views and the left view's true disparity for a robot at `pose`;
    /// `noise_seed` seeds the sensor noise.
    pub fn render(&mut self, pose: &Pose, noise_seed: u64) -> Rendered {
        self.frame(pose, noise_seed, false)
    }

    /// The naive reference for [`Renderer::render`]: the same frame with every footprint
    /// tested on every ray (slow in a world of many objects).
    pub fn render_reference(&mut self, pose: &Pose, noise_seed: u64) -> Rendered {
        self.frame(pose, noise_seed, true)
    }

    fn frame(&mut self, pose: &Pose, noise_seed: u64, every_object: bool) -> Rendered {
        let (w, h) = (self.rig.width, self.rig.height);
        let (lc, rc, fwd, right) = self.rig.centres(pose);
        let mut left = vec![0u8; w * h];
        let mut rimg = vec![0u8; w * h];
        let mut disparity = vec![0f32; w * h];
        // Each view sets every element.
        let mut acc = std::mem::take(&mut self.acc);
        self.view(lc, fwd, right, &mut acc, Some(&mut disparity), every_object);
        self.finish(&acc, &mut left, 1.0, 0.0, mix64(noise_seed ^ 0x1EF7));
        self.view(rc, fwd, right, &mut acc, None, every_object);
        let (g, o) = (self.right_gain, self.right_offset);
        self.finish(&acc, &mut rimg, g, o, mix64(noise_seed ^ 0x0021_76D7));
        self.acc = acc;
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
        every_object: bool,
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
        let mut marks = std::mem::take(&mut self.marks);
        // The grid's pads hold for cameras near the world (see `crate::grid`); elsewhere
        // (a robot that drove far off, a pose that is not finite) every object is tested.
        let every_object = every_object
            || !(self.scene.grid.in_safe([c[0] as f64, c[1] as f64])
                && fwd.iter().chain(&right).all(|v| v.is_finite()));
        let scene = &self.scene;
        let mut cast = |d: [f32; 2], hits: &mut Vec<Hit>| {
            if every_object {
                scene.cast_all(c, d, hits);
            } else {
                scene.cast(&mut marks, c, d, hits);
            }
        };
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
            cast(r0.d, &mut hits0);
            cast(r1.d, &mut hits1);
            for (y, out) in col.iter_mut().enumerate() {
                let s = self.scene.row_s[y];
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
                        let o = &self.scene.objects[a.obj as usize];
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
                cast(r.d, &mut hits0);
                for y in 0..h {
                    let z = match surface(&hits0, cam_h, self.scene.row_s[y]) {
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
        self.marks = marks;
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
                let o = &self.scene.objects[hit.obj as usize];
                let wv = hit.t_in * inv_f;
                let wu = 0.5 * wv * r.dl / hit.cos.max(0.2);
                let v = cam_h - hit.t_in * s;
                o.texture.sample(hit.u, v, (wu * wv).sqrt()) * hit.shade
            }
            Surface::Cap(i, z) => {
                let o = &self.scene.objects[hits[i].obj as usize];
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

impl Scene {
    /// The hits of a ray from `c` along `d`, nearest first: those of every object in the
    /// cells it crosses up to where they settle every row (see the module header), which
    /// include all of [`Scene::cast_all`]'s that any row looks at.
    fn cast(&self, marks: &mut Marks, c: [f32; 2], d: [f32; 2], hits: &mut Vec<Hit>) {
        hits.clear();
        let now = marks.next();
        // Rows `first..` are settled by the hits accounted for so far.
        let mut first = self.row_s.len();
        let walk = self
            .grid
            .walk([c[0] as f64, c[1] as f64], [d[0] as f64, d[1] as f64]);
        for (cell, t_exit) in walk {
            for &k in self.grid.cell(cell) {
                let k = k as usize;
                if marks.stamp[k] == now {
                    continue;
                }
                marks.stamp[k] = now;
                #[cfg(test)]
                {
                    marks.tested += 1;
                }
                if let Some(hit) = self.hit(k, c, d) {
                    marks.pending.push(hits.len() as u32);
                    hits.push(hit);
                }
            }
            // Every hit not found yet enters beyond `t_exit`, so beyond `tau`: the hits
            // entering before `tau` are all known, and so is the order among them.
            let tau = ((t_exit - 1e-6 * (1.0 + t_exit)) as f32).max(0.0);
            let mut i = 0;
            while i < marks.pending.len() {
                let hit = &hits[marks.pending[i] as usize];
                if hit.t_in <= tau {
                    first = self.first_settled(hit, first);
                    marks.pending.swap_remove(i);
                } else {
                    i += 1;
                }
            }
            if self.settled(first, tau) {
                break;
            }
        }
        sort_hits(hits);
    }

    /// The naive reference for [`Scene::cast`]: every object's hit, nearest first.
    fn cast_all(&self, c: [f32; 2], d: [f32; 2], hits: &mut Vec<Hit>) {
        hits.clear();
        hits.extend((0..self.objects.len()).filter_map(|k| self.hit(k, c, d)));
        sort_hits(hits);
    }

    /// Whether [`surface`] stops at `hit` on the row with slope `s` (it shows `hit`, its
    /// top, or, the ray being below the floor there, the floor). Exactly `surface`'s
    /// tests, so that, each being monotonic in `s`, a hit settles every row from some
    /// row down.
    #[inline]
    fn settles(&self, hit: &Hit, s: f32) -> bool {
        let z_in = self.cam_h - hit.t_in * s;
        z_in < 0.0 || z_in <= hit.top || (s > 0.0 && self.cam_h - hit.t_out * s <= hit.top)
    }

    /// The first row that `hit` or one of the rows `first..` settles.
    fn first_settled(&self, hit: &Hit, first: usize) -> usize {
        if first == 0 || !self.settles(hit, self.row_s[first - 1]) {
            return first;
        }
        self.row_s[..first - 1].partition_point(|&s| !self.settles(hit, s))
    }

    /// Whether every row is settled, given that hits settle the rows `first..` and that
    /// every hit not yet accounted for enters at or beyond `tau`. A later hit cannot show
    /// on a row that looks up over the tallest object there, nor on one that reaches the
    /// floor before `tau`; in both cases the row sees what it would without it.
    fn settled(&self, first: usize, tau: f32) -> bool {
        let (cam_h, above) = (self.cam_h, self.above);
        let over = self.row_s[..above].partition_point(|&s| cam_h - tau * s > self.top_max);
        if first <= over {
            return true;
        }
        over == above
            && (first <= above
                || above == self.row_s.len()
                || cam_h - tau * self.row_s[above] < 0.0)
    }

    /// Where the ray from `c` along `d` enters and leaves object `k`, if it does in front of
    /// the camera.
    #[inline]
    fn hit(&self, k: usize, c: [f32; 2], d: [f32; 2]) -> Option<Hit> {
        let (ambient, light_h) = (self.ambient, self.light_h);
        let o = &self.objects[k];
        match &o.shape {
            Prepared::Poly { edges } => {
                let mut t_in = f32::NEG_INFINITY;
                let mut t_out = f32::INFINITY;
                let mut enter = 0usize;
                for (i, e) in edges.iter().enumerate() {
                    let num = e.normal[0] * (e.a[0] - c[0]) + e.normal[1] * (e.a[1] - c[1]);
                    let den = e.normal[0] * d[0] + e.normal[1] * d[1];
                    if den.abs() < 1e-12 {
                        if num < 0.0 {
                            return None;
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
                        return None;
                    }
                }
                if t_in <= 1e-4 || t_in > t_out {
                    return None;
                }
                let e = &edges[enter];
                let p = [c[0] + t_in * d[0], c[1] + t_in * d[1]];
                let u = e.u0 + (p[0] - e.a[0]) * e.dir[0] + (p[1] - e.a[1]) * e.dir[1];
                let dl = (d[0] * d[0] + d[1] * d[1]).sqrt();
                let cos = -(e.normal[0] * d[0] + e.normal[1] * d[1]) / dl;
                Some(Hit {
                    t_in,
                    t_out,
                    u,
                    shade: e.shade,
                    cos,
                    top: o.height,
                    obj: k as u32,
                    face: enter as u32,
                })
            }
            Prepared::Circle { c: cc, r } => {
                let (ox, oy) = (c[0] - cc[0], c[1] - cc[1]);
                let a = d[0] * d[0] + d[1] * d[1];
                let b = d[0] * ox + d[1] * oy;
                let q = ox * ox + oy * oy - r * r;
                let disc = b * b - a * q;
                if disc <= 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                let t_in = (-b - sq) / a;
                let t_out = (-b + sq) / a;
                if t_in <= 1e-4 {
                    return None;
                }
                let n = [(ox + t_in * d[0]) / r, (oy + t_in * d[1]) / r];
                let lambert = (n[0] * light_h[0] + n[1] * light_h[1]).max(0.0);
                let cos = -(n[0] * d[0] + n[1] * d[1]) / a.sqrt();
                Some(Hit {
                    t_in,
                    t_out,
                    u: n[1].atan2(n[0]) * r,
                    shade: ambient + lambert,
                    cos,
                    top: o.height,
                    obj: k as u32,
                    face: u32::MAX,
                })
            }
        }
    }
}

/// Nearest first; ties (rare: coincident faces) by object, so that the order is the same
/// whichever objects a ray tested (and does not depend on the sort's implementation).
fn sort_hits(hits: &mut [Hit]) {
    hits.sort_unstable_by(|a, b| a.t_in.total_cmp(&b.t_in).then(a.obj.cmp(&b.obj)));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` boxes, one per square metre on a jittered grid around a clear start.
    fn field(n: usize) -> World {
        let mut g = SplitMix64::new(5);
        let side = ((n + 9) as f64).sqrt().ceil() as i64;
        let mut text = String::new();
        let mut placed = 0;
        'fill: for i in -side / 2..=side / 2 {
            for j in -side / 2..=side / 2 {
                if placed == n {
                    break 'fill;
                }
                if i.abs() <= 1 && j.abs() <= 1 {
                    continue;
                }
                let (x, y) = (i as f64 + 0.3 * g.next_f64(), j as f64 + 0.3 * g.next_f64());
                let height = 0.05 + 0.8 * g.next_f64();
                text += &format!(
                    "[[box]]\ncenter = [{x}, {y}]\nsize = [0.3, 0.2]\nrotation_deg = {}\nheight = {height}\n",
                    360.0 * g.next_f64()
                );
                placed += 1;
            }
        }
        World::parse("field.toml", &text).unwrap()
    }

    /// Objects tested per ray over one frame.
    fn tested_per_ray(world: &World) -> f64 {
        let rig = CameraRig {
            width: 64,
            height: 48,
            ..CameraRig::default()
        };
        let mut r = Renderer::new(world, rig).unwrap();
        let headings = 8;
        for k in 0..headings {
            let heading = k as f64 * std::f64::consts::TAU / headings as f64;
            r.render(
                &Pose {
                    heading,
                    ..Pose::default()
                },
                1,
            );
        }
        // Two rays per column in each view, and one more in the left view for the truth.
        r.marks.tested as f64 / (headings * 5 * rig.width) as f64
    }

    /// Sixteen times the objects at the same density: about as many tested per ray (7.7
    /// and 9.8 when this was written), where the reference tests all of them.
    #[test]
    fn a_rays_cost_does_not_grow_with_the_object_count() {
        let small = tested_per_ray(&field(1_000));
        let large = tested_per_ray(&field(16_000));
        assert!(small > 1.0 && large < 1.5 * small, "{small} then {large}");
        assert!(large < 100.0, "{large}");
    }
}
