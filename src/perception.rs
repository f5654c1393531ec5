//! Perception by stereo matching for the loop ([`pilot::Perception`]), within the memory
//! budget, and the faults the tests inject into it.

use std::time::{Duration, Instant};

use anyhow::Result;
use camera::calib::{Rectifier, StereoCalibration};
use camera::{GrayFrame, StereoPair};
use pilot::Perception;
use stereo::{DisparityMap, ImageView, MatchParams};

use crate::device::{AnyMatcher, Device};

/// Perception by stereo matching, with optional rectification. The matcher (on the CPU, or
/// on the GPU with [`on`](Self::on)) and the rectification maps are built for the first
/// pair's size and reused.
pub struct Matching {
    params: MatchParams,
    device: Device,
    threads: usize,
    budget: crate::budget::Budget,
    calib: Option<StereoCalibration>,
    built: Option<Built>,
    map: DisparityMap,
}

struct Built {
    size: (usize, usize),
    matcher: AnyMatcher,
    rectify: Option<(Rectifier, GrayFrame, GrayFrame)>,
}

impl Matching {
    /// Matching with `params` on `threads` threads, rectifying with `calib` when given,
    /// within `budget` (checked when the matcher is built for the first pair's size).
    pub fn new(
        params: MatchParams,
        threads: usize,
        calib: Option<StereoCalibration>,
        budget: crate::budget::Budget,
    ) -> Self {
        Self {
            params,
            device: Device::Cpu,
            threads,
            budget,
            calib,
            built: None,
            map: DisparityMap::new(0, 0),
        }
    }

    /// Matching on `device` (the CPU by default). The caller has checked the device and the
    /// parameters ([`crate::device::DeviceArgs`]); the GPU matcher is built in
    /// [`prepare`](Self::prepare).
    pub fn on(mut self, device: Device) -> Self {
        self.device = device;
        self
    }

    /// The rectification in use (after [`prepare`](Self::prepare)), for the camera model.
    pub fn rectification(&self) -> Option<&camera::calib::Rectification> {
        self.built
            .as_ref()
            .and_then(|b| b.rectify.as_ref())
            .map(|(r, _, _)| r.rectification())
    }

    /// Builds the matcher (and rectification maps) for pairs of this size, so that the
    /// first pair does not pay for it and configuration errors show before any motion.
    pub fn prepare(&mut self, width: usize, height: usize) -> Result<()> {
        if self
            .built
            .as_ref()
            .is_some_and(|b| b.size == (width, height))
        {
            return Ok(());
        }
        self.params.validate_for(width, height)?;
        // Rectification: two float maps while building, two tables and two frames after.
        let rectify_bytes = if self.calib.is_some() {
            (width as u64)
                .saturating_mul(height as u64)
                .saturating_mul(72)
        } else {
            0
        };
        crate::budget::check_matching(
            self.budget,
            &self.params,
            width,
            height,
            self.threads,
            rectify_bytes,
        )?;
        let matcher =
            AnyMatcher::new(self.device, self.params, width, height, self.threads as u32)?;
        let rectify = match &self.calib {
            Some(c) => {
                let scaled = c.scaled_to(width, height)?;
                let r = Rectifier::new(&scaled, width, height)?;
                let blank = GrayFrame::filled(width, height, 0)?;
                Some((r, blank.clone(), blank))
            }
            None => None,
        };
        self.built = Some(Built {
            size: (width, height),
            matcher,
            rectify,
        });
        self.map = DisparityMap::new(width, height);
        Ok(())
    }
}

fn view(f: &GrayFrame) -> ImageView<'_> {
    ImageView::new(f.data(), f.width(), f.height(), f.stride())
        .expect("a GrayFrame is always a valid image")
}

impl Perception for Matching {
    fn perceive(&mut self, pair: &StereoPair) -> Result<f64> {
        let size = (pair.width(), pair.height());
        if let Some(b) = &self.built
            && b.size != size
        {
            anyhow::bail!(
                "pair {} is {}x{} but earlier pairs were {}x{}",
                pair.sequence(),
                size.0,
                size.1,
                b.size.0,
                b.size.1
            );
        }
        self.prepare(size.0, size.1)?;
        let b = self.built.as_mut().expect("prepared above");
        let t = Instant::now();
        let (l, r) = match &mut b.rectify {
            Some((rect, l, r)) => {
                rect.rectify_into(pair, l, r)?;
                (&*l, &*r)
            }
            None => (pair.left(), pair.right()),
        };
        b.matcher.compute(&view(l), &view(r), &mut self.map)?;
        Ok(t.elapsed().as_secs_f64() * 1e3)
    }

    fn map(&self) -> &DisparityMap {
        &self.map
    }

    fn max_disp(&self) -> f32 {
        self.params.range.max() as f32
    }

    fn images<'a>(&'a self, pair: &'a StereoPair) -> (&'a GrayFrame, &'a GrayFrame) {
        match self.built.as_ref().and_then(|b| b.rectify.as_ref()) {
            Some((_, l, r)) => (l, r),
            None => (pair.left(), pair.right()),
        }
    }
}

/// Faults the tests inject through the environment, in debug builds only (a release build
/// ignores the variable): `STEREOPILOT_TEST_FAULT=slow-perception=MS` sleeps `MS`
/// milliseconds before every map, as a slow machine would; `panic-after=N` panics in the loop
/// on the map after `N` maps, to prove that a panic stops the motors.
pub fn with_test_faults(inner: Box<dyn Perception>) -> Box<dyn Perception> {
    if !cfg!(debug_assertions) {
        return inner;
    }
    let Ok(spec) = std::env::var("STEREOPILOT_TEST_FAULT") else {
        return inner;
    };
    let number = |key: &str| spec.strip_prefix(key).and_then(|v| v.parse::<u64>().ok());
    let fault = if let Some(ms) = number("slow-perception=") {
        Fault::Slow(Duration::from_millis(ms))
    } else if let Some(n) = number("panic-after=") {
        Fault::PanicAfter(n)
    } else {
        return inner;
    };
    Box::new(Faulty {
        inner,
        fault,
        maps: 0,
    })
}

enum Fault {
    Slow(Duration),
    PanicAfter(u64),
}

struct Faulty {
    inner: Box<dyn Perception>,
    fault: Fault,
    maps: u64,
}

impl Perception for Faulty {
    fn perceive(&mut self, pair: &StereoPair) -> Result<f64> {
        match self.fault {
            Fault::Slow(d) => std::thread::sleep(d),
            Fault::PanicAfter(n) if self.maps >= n => {
                panic!("test fault: panic in the loop after {n} maps")
            }
            Fault::PanicAfter(_) => {}
        }
        self.maps += 1;
        self.inner.perceive(pair)
    }
    fn map(&self) -> &DisparityMap {
        self.inner.map()
    }
    fn max_disp(&self) -> f32 {
        self.inner.max_disp()
    }
    fn images<'a>(&'a self, pair: &'a StereoPair) -> (&'a GrayFrame, &'a GrayFrame) {
        self.inner.images(pair)
    }
}
