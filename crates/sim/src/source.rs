//! The simulation behind the project's traits: a [`camera::FrameSource`], a
//! [`motor::MotorSink`], and a handle for ground truth and the summary, all sharing one
//! [`Simulation`].

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use camera::{FrameSource, SourceError, SourceInfo, SourceStats, StereoPair};
use motor::MotorSink;

use crate::sim::{GroundTruth, Simulation, Summary};

type Shared = Arc<Mutex<Simulation>>;

fn lock(s: &Shared) -> MutexGuard<'_, Simulation> {
    s.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Splits a simulation into its frame source, motor sink and handle.
pub fn connect(sim: Simulation) -> (SimSource, SimMotor, SimHandle) {
    let shared = Arc::new(Mutex::new(sim));
    (
        SimSource {
            sim: shared.clone(),
            stats: SourceStats::default(),
        },
        SimMotor {
            sim: shared.clone(),
        },
        SimHandle { sim: shared },
    )
}

/// Frames from the simulation: each `next_pair` advances it by one frame (ignoring the
/// timeout: rendering never waits) and returns `Ok(None)` when the time is up. The pair's
/// timestamp is simulated time; its skew is zero.
#[derive(Debug)]
pub struct SimSource {
    sim: Shared,
    stats: SourceStats,
}

impl FrameSource for SimSource {
    fn next_pair(&mut self, _timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        let mut sim = lock(&self.sim);
        let Some(frame) = sim.step() else {
            return Ok(None);
        };
        sim.last_truth = Some(frame.truth);
        drop(sim);
        let pair = StereoPair::new(
            frame.left,
            frame.right,
            frame.time,
            Duration::ZERO,
            frame.index,
        )
        .map_err(|e| SourceError::Invalid {
            what: "simulation".into(),
            reason: e.to_string(),
        })?;
        self.stats.pairs += 1;
        self.stats.last_skew = Some(Duration::ZERO);
        Ok(Some(pair))
    }

    fn info(&self) -> SourceInfo {
        let sim = lock(&self.sim);
        let c = sim.config();
        SourceInfo {
            description: format!(
                "simulation {}, {}x{} @ {} fps, {} s, seed {}",
                sim.world().name,
                c.camera.width,
                c.camera.height,
                c.fps,
                c.seconds,
                c.seed
            ),
            width: c.camera.width,
            height: c.camera.height,
            nominal_fps: Some(c.fps),
            details: vec![
                sim.world().description.clone(),
                format!(
                    "f = {:.2} px, cx = {:.1}, cy = {:.1}, baseline {} m, height {} m",
                    c.camera.focal_px(),
                    c.camera.cx(),
                    c.camera.cy(),
                    c.camera.baseline_m,
                    c.camera.height_m
                ),
            ],
        }
    }

    fn stats(&self) -> SourceStats {
        self.stats
    }
}

/// Motor bytes into the simulation: each byte sets the command until the next one. Resent
/// bytes (a keepalive) change nothing.
#[derive(Debug, Clone)]
pub struct SimMotor {
    sim: Shared,
}

impl MotorSink for SimMotor {
    fn send(&mut self, byte: u8) -> Result<(), motor::Error> {
        lock(&self.sim).apply_byte(byte);
        Ok(())
    }
}

/// Looks into the shared simulation: ground truth for an oracle policy, the summary.
#[derive(Debug, Clone)]
pub struct SimHandle {
    sim: Shared,
}

impl SimHandle {
    /// The true disparity of the last frame the source delivered.
    pub fn truth(&self) -> Option<GroundTruth> {
        lock(&self.sim).last_truth().cloned()
    }

    /// What the run did so far.
    pub fn summary(&self) -> Summary {
        lock(&self.sim).summary()
    }

    /// Runs `f` with the simulation locked.
    pub fn with<R>(&self, f: impl FnOnce(&mut Simulation) -> R) -> R {
        f(&mut lock(&self.sim))
    }
}
