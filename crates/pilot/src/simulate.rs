//! One closed-loop simulation: a world rendered by the simulator, the loop driving the
//! simulated robot with the very bytes `run` would send.
//!
//! The binary's `sim` (one world, or `--suite`) and the Python package's `sim.run` both run
//! simulations through here, so a row means the same wherever it was produced. What is
//! theirs stays theirs: the memory budget, files, the preview and the remote are the
//! binary's; they reach the loop through [`Options`] (taps, command input, interruption).
//! The perception is the caller's too (matching within the binary's budget, a plain matcher
//! in Python); only the oracle, which reads the running simulation, is built here.

use std::time::Instant;

use anyhow::{Context, Result};
use avoid::floor::{FloorDetector, FloorParams};
use avoid::memory::{MemoryParams, ObstacleMemory};
use avoid::{DecisionParams, Policy, RowBand};
use camera::{FrameSource, GrayFrame, StereoPair};
use motor::{MotorSink, NibbleOrder};
use sim::{SimConfig, SimHandle, Simulation, World};
use stereo::DisparityMap;

use crate::{Clock, Label, Memory, Motors, Options, Perception, Remembering, run_loop};

/// Who drives in a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SimPolicy {
    /// The original design's rules on the matched map.
    Seed,
    /// Our policy on the matched map, with the obstacle memory.
    Default,
    /// Our policy with the memory, on the renderer's true disparity instead of matching:
    /// what perfect perception would do.
    Oracle,
    /// Our policy on the matched map without the memory (to show what the memory adds).
    NoMemory,
}

impl SimPolicy {
    /// Every policy, in the suite's order.
    pub const ALL: [SimPolicy; 4] = [
        SimPolicy::Seed,
        SimPolicy::NoMemory,
        SimPolicy::Default,
        SimPolicy::Oracle,
    ];

    /// The command line's name.
    pub fn name(self) -> &'static str {
        match self {
            SimPolicy::Seed => "seed",
            SimPolicy::Default => "default",
            SimPolicy::Oracle => "oracle",
            SimPolicy::NoMemory => "no-memory",
        }
    }

    /// The policy named `name`.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Whether the obstacle memory is on.
    pub fn memory(self) -> bool {
        matches!(self, SimPolicy::Default | SimPolicy::Oracle)
    }
}

/// What the robot knows about itself and its camera, shared by the memory and the rows
/// the decision looks at.
pub fn decision_params(policy: SimPolicy) -> DecisionParams {
    DecisionParams {
        policy: if policy == SimPolicy::Seed {
            Policy::Seed
        } else {
            Policy::Default
        },
        // The camera is 10 cm above the floor: below ~70% of the height the floor itself
        // is nearer than the slow-down distance.
        rows: RowBand {
            top: 0.0,
            bottom: 0.7,
        },
        ..Default::default()
    }
}

/// The simulation's settings besides the world: `seconds` and `fps` of simulated time and
/// the seed of the sensor noise (the motors take `left-right` bytes).
pub fn config(seconds: f64, fps: f64, seed: u64) -> SimConfig {
    SimConfig {
        fps,
        seconds,
        seed,
        order: NibbleOrder::LeftRight,
        ..Default::default()
    }
}

/// Refuses simulated times and frame rates the loop cannot run, with the flags' names.
pub fn check(seconds: f64, fps: f64) -> Result<()> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0) {
        anyhow::bail!("--seconds {seconds}: must be more than 0 and at most 3600");
    }
    // The loop stops the motors after 200 ms without a pair; simulated cameras deliver
    // one every 1 / fps of simulated time.
    if !(fps.is_finite() && (5.0..=120.0).contains(&fps)) {
        anyhow::bail!(
            "--fps {fps}: must be from 5 (a pair at least every 200 ms, the loop's stall limit) to 120"
        );
    }
    Ok(())
}

/// The hex FNV-1a 64 of the poses' bits: two runs with the same digest drove the same path.
pub fn path_digest(path: &[sim::Pose]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in path {
        for v in [p.x, p.y, p.heading] {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    format!("{h:016x}")
}

/// The simulator's true disparity as the perception.
struct Oracle {
    handle: SimHandle,
    max_disp: f32,
    map: DisparityMap,
}

impl Perception for Oracle {
    fn perceive(&mut self, _pair: &StereoPair) -> Result<f64> {
        let map = &mut self.map;
        self.handle.with(|sim| -> Result<()> {
            let t = sim
                .last_truth()
                .context("the simulation delivered no ground truth")?;
            if (map.width(), map.height()) != (t.width, t.height) {
                *map = DisparityMap::new(t.width, t.height);
            }
            map.as_mut_slice().copy_from_slice(&t.data);
            Ok(())
        })?;
        Ok(0.0)
    }
    fn max_disp(&self) -> f32 {
        self.max_disp
    }
    fn map(&self) -> &DisparityMap {
        &self.map
    }
    fn images<'a>(&'a self, pair: &'a StereoPair) -> (&'a GrayFrame, &'a GrayFrame) {
        (pair.left(), pair.right())
    }
}

/// One simulation, built and checked (start pose, perception, memory), not yet run.
pub struct Planned {
    policy: SimPolicy,
    simulation: Simulation,
    /// `None` for the oracle, which reads the running simulation.
    perception: Option<Box<dyn Perception>>,
    max_disp: f32,
    memory: Option<Remembering>,
    decider: avoid::Decider,
}

/// Builds one simulation of `world` and everything its loop needs; every refusal happens
/// here. `perception` makes the matching perception for the rig's `(width, height)` (not
/// called for the oracle); `max_disp` is the oracle's range, the matcher's end.
pub fn plan(
    world: &World,
    policy: SimPolicy,
    config: SimConfig,
    max_disp: f32,
    perception: impl FnOnce(usize, usize) -> Result<Box<dyn Perception>>,
) -> Result<Planned> {
    let simulation = Simulation::new(world, config)?;
    let rig = *simulation.rig();
    let params = decision_params(policy);
    let decider = params.build()?;
    let perception = if policy == SimPolicy::Oracle {
        None
    } else {
        Some(perception(rig.width, rig.height)?)
    };
    let memory = if policy.memory() {
        let geometry = rig.geometry();
        let floor = FloorDetector::new(geometry, FloorParams::default(), rig.width, rig.height)?;
        Some(Remembering::new(
            ObstacleMemory::new(geometry, MemoryParams::default())?,
            Some(floor),
            params.regions,
        ))
    } else {
        None
    };
    Ok(Planned {
        policy,
        simulation,
        perception,
        max_disp,
        memory,
        decider,
    })
}

/// A finished simulation: everything in `summary` depends on the world, the settings and
/// the seed only (the loop runs on simulated time); `match_ms` is this machine's.
pub struct Finished {
    /// Who drove.
    pub policy: SimPolicy,
    /// The simulator's account: collisions, distance, clearance, the path.
    pub summary: sim::Summary,
    /// Median matching milliseconds per frame (0 for the oracle).
    pub match_ms: f64,
}

/// The simulated cameras, delivering each pair at its simulated time of the wall clock when
/// `start` is set (as fast as they render otherwise).
struct Paced {
    inner: sim::SimSource,
    start: Option<Instant>,
}

impl FrameSource for Paced {
    fn next_pair(
        &mut self,
        timeout: std::time::Duration,
    ) -> Result<Option<StereoPair>, camera::SourceError> {
        let pair = self.inner.next_pair(timeout)?;
        if let (Some(start), Some(p)) = (self.start, &pair) {
            let due = start + p.timestamp();
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        Ok(pair)
    }
    fn info(&self) -> camera::SourceInfo {
        self.inner.info()
    }
    fn stats(&self) -> camera::SourceStats {
        self.inner.stats()
    }
}

impl Planned {
    /// Runs the simulation through the run loop on simulated time, with the caller's taps,
    /// command input and interruption in `opts` (its clock and order are set here); paced to
    /// the wall clock when `real_time` (someone watches), as fast as it renders otherwise.
    pub fn run(self, opts: Options, real_time: bool) -> Result<Finished> {
        self.run_watched(opts, real_time, |_| Vec::new())
    }

    /// [`Planned::run`] with more taps made from the running simulation's handle (those
    /// that show the true pose or the world, as Foxglove's does).
    pub fn run_watched(
        mut self,
        mut opts: Options,
        real_time: bool,
        watch: impl FnOnce(&sim::SimHandle) -> Vec<Box<dyn crate::Tap>>,
    ) -> Result<Finished> {
        let order = NibbleOrder::LeftRight;
        let (source, sink, handle) = sim::connect(self.simulation);
        opts.taps.extend(watch(&handle));
        let mut source = Paced {
            inner: source,
            start: real_time.then(Instant::now),
        };
        let mut perception = self.perception.unwrap_or_else(|| {
            Box::new(Oracle {
                handle: handle.clone(),
                max_disp: self.max_disp,
                map: DisparityMap::new(0, 0),
            })
        });
        let label = Label::new(order);
        let mut motors = Motors::open(
            Box::new(move || Ok(Box::new(sink.clone()) as Box<dyn MotorSink + Send>)),
            label,
            Clock::Source,
        )?;
        opts.order = order;
        opts.clock = Clock::Source;
        let result = run_loop(
            &mut source,
            &mut *perception,
            &mut self.decider,
            self.memory.as_mut().map(|m| m as &mut dyn Memory),
            &mut motors,
            &mut opts,
            &mut |_| {},
        );
        motors.shutdown()?;
        let (_, looped) = result?;
        Ok(Finished {
            policy: self.policy,
            summary: handle.summary(),
            match_ms: looped.median_match_ms(),
        })
    }
}
