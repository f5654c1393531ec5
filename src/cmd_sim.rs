//! `stereopilot sim`: the run loop closed through the simulator: rendered pairs in, the
//! robot driven by the very bytes `run` would send.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use avoid::memory::{CameraGeometry, MemoryParams, ObstacleMemory};
use avoid::{DecisionParams, Policy, RowBand};
use camera::replay::Recorder;
use camera::{GrayFrame, StereoPair};
use indicatif::{ProgressBar, ProgressStyle};
use motor::{MotorSink, NibbleOrder};
use rayon::prelude::*;
use sim::{SimConfig, SimHandle, Simulation, World};
use stereo::DisparityMap;

use crate::method::{MethodArgs, Preset, describe};
use crate::pilot::{Label, Matching, Memory, Motors, Options, Perception, Remembering, run_loop};

/// Who drives in a simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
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
    const ALL: [SimPolicy; 4] = [
        SimPolicy::Seed,
        SimPolicy::NoMemory,
        SimPolicy::Default,
        SimPolicy::Oracle,
    ];

    fn name(self) -> &'static str {
        match self {
            SimPolicy::Seed => "seed",
            SimPolicy::Default => "default",
            SimPolicy::Oracle => "oracle",
            SimPolicy::NoMemory => "no-memory",
        }
    }

    fn memory(self) -> bool {
        matches!(self, SimPolicy::Default | SimPolicy::Oracle)
    }
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A bundled world (see --list) or a world file (TOML, see crates/sim/WORLDS.md).
    #[arg(long, default_value = "room")]
    pub world: String,
    /// Simulated seconds.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Frames per simulated second.
    #[arg(long, default_value_t = 15.0)]
    pub fps: f64,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// seed, default (with the obstacle memory), oracle (ground truth instead of matching)
    /// or no-memory (default without the memory).
    #[arg(long, value_enum, default_value = "default")]
    pub policy: SimPolicy,
    /// Record the simulated pairs in `run`'s recording format (replay with `run --replay`).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Draw the world and the robot's path to this PNG (with --suite: a folder, one per world).
    #[arg(long, value_name = "OUT.png")]
    pub plot: Option<PathBuf>,
    /// Rewrite this PNG once a second with run's preview (left, right, disparity, decision).
    #[arg(long, value_name = "FILE.png")]
    pub preview: Option<PathBuf>,
    /// Write the figures as JSON.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Every bundled world with every policy; one table.
    #[arg(long, conflicts_with_all = ["world", "policy", "record", "preview"])]
    pub suite: bool,
    /// With --suite: only these worlds (comma-separated).
    #[arg(long, value_delimiter = ',', requires = "suite")]
    pub worlds: Vec<String>,
    /// With --suite: only these policies (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', requires = "suite")]
    pub policies: Vec<SimPolicy>,
    /// List the bundled worlds.
    #[arg(long)]
    pub list: bool,
    /// Matching flags (default: --preset steer).
    #[command(flatten)]
    pub method: MethodArgs,
}

/// What the robot knows about itself and its camera, shared by the memory and the rows
/// the decision looks at.
fn decision_params(policy: SimPolicy) -> DecisionParams {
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

/// One finished simulation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Outcome {
    pub world: String,
    pub policy: SimPolicy,
    pub collisions: usize,
    pub distance_m: f64,
    pub min_clearance_m: f64,
    pub frames: u64,
    pub match_ms: f64,
    pub seconds: f64,
    #[serde(skip)]
    pub summary: sim::Summary,
}

/// Settings of one simulation besides the world and policy.
#[derive(Clone)]
pub struct Setup {
    pub seconds: f64,
    pub fps: f64,
    pub seed: u64,
    pub method: stereo::MatchParams,
}

/// Runs one simulation through the run loop.
pub fn simulate(
    world: &World,
    policy: SimPolicy,
    setup: &Setup,
    record: Option<Recorder>,
    preview: Option<PathBuf>,
) -> Result<Outcome> {
    let order = NibbleOrder::LeftRight;
    let config = SimConfig {
        fps: setup.fps,
        seconds: setup.seconds,
        seed: setup.seed,
        order,
        ..Default::default()
    };
    let simulation = Simulation::new(world, config)?;
    let rig = *simulation.rig();
    let (mut source, sink, handle) = sim::connect(simulation);
    let label = Label::new(order);
    let mut motors = Motors::open(
        Box::new(move || Ok(Box::new(sink.clone()) as Box<dyn MotorSink + Send>)),
        label,
    )?;
    let params = decision_params(policy);
    let mut decider = params.build()?;
    let max_disp = setup.method.range.max() as f32;
    let mut perception: Box<dyn Perception> = if policy == SimPolicy::Oracle {
        Box::new(Oracle {
            handle: handle.clone(),
            max_disp,
            map: DisparityMap::new(0, 0),
        })
    } else {
        Box::new(Matching::new(setup.method, 1, None))
    };
    let mut memory = if policy.memory() {
        let geometry = CameraGeometry {
            focal_px: rig.focal_px() as f32,
            cx: rig.cx() as f32,
            cy: rig.cy() as f32,
            baseline_m: rig.baseline_m as f32,
            height_m: rig.height_m as f32,
        };
        Some(Remembering::new(
            ObstacleMemory::new(geometry, MemoryParams::default())?,
            params.regions,
        ))
    } else {
        None
    };
    let mut opts = Options::new(order);
    opts.record = record;
    opts.preview = preview;
    let result = run_loop(
        &mut source,
        &mut *perception,
        &mut decider,
        memory.as_mut().map(|m| m as &mut dyn Memory),
        &mut motors,
        &mut opts,
        &mut |_| {},
    );
    motors.shutdown()?;
    if let Some(rec) = opts.record.take() {
        rec.finish()?;
    }
    let (_, looped) = result?;
    let summary = handle.summary();
    Ok(Outcome {
        world: summary.world.clone(),
        policy,
        collisions: summary.collisions,
        distance_m: summary.distance_m,
        min_clearance_m: summary.min_clearance_m,
        frames: summary.frames,
        match_ms: looped.median_match_ms(),
        seconds: summary.seconds,
        summary,
    })
}

/// A bundled world by name, or a world file.
pub fn load_world(spec: &str) -> Result<World> {
    if let Some(w) = sim::worlds::load(spec) {
        return Ok(w?);
    }
    let path = Path::new(spec);
    if !path.exists() {
        let names: Vec<&str> = sim::worlds::names().collect();
        bail!(
            "no bundled world or file `{spec}` (bundled: {})",
            names.join(", ")
        );
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(World::parse(&path.display().to_string(), &text)?)
}

/// Writes the top-down plot of these runs of one world.
pub fn write_plot(path: &Path, world: &World, runs: &[&Outcome]) -> Result<()> {
    let (w, h) = (800, 800);
    let labelled: Vec<(&str, &sim::Summary)> =
        runs.iter().map(|o| (o.policy.name(), &o.summary)).collect();
    let rgb = sim::plot::render(world, &labelled, w, h)
        .map_err(|e| anyhow::anyhow!("drawing the plot: {e}"))?;
    let img = stereopilot_io::RgbImage {
        width: w as usize,
        height: h as usize,
        data: rgb,
    };
    stereopilot_io::write_png_rgb(path, &img)?;
    Ok(())
}

fn table(rows: &[Outcome]) -> String {
    let mut s = format!(
        "{:<11} {:<10} {:>10} {:>11} {:>12} {:>7} {:>9}\n",
        "world", "policy", "collisions", "distance m", "clearance m", "frames", "match ms"
    );
    for o in rows {
        s.push_str(&format!(
            "{:<11} {:<10} {:>10} {:>11.2} {:>12.3} {:>7} {:>9.2}\n",
            o.world,
            o.policy.name(),
            o.collisions,
            o.distance_m,
            o.min_clearance_m,
            o.frames,
            o.match_ms
        ));
    }
    s
}

pub fn run(a: Args) -> Result<()> {
    if a.list {
        for (name, text) in sim::worlds::bundled() {
            let w = World::parse(name, text)?;
            println!("{name:<11} {}", w.description);
        }
        return Ok(());
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 3600.0) {
        bail!(
            "--seconds {}: must be more than 0 and at most 3600",
            a.seconds
        );
    }
    if !(a.fps.is_finite() && a.fps > 0.0 && a.fps <= 120.0) {
        bail!("--fps {}: must be more than 0 and at most 120", a.fps);
    }
    let mut method = a.method.clone();
    method.preset.get_or_insert(Preset::Steer);
    let setup = Setup {
        seconds: a.seconds,
        fps: a.fps,
        seed: a.seed,
        method: method.params(64)?,
    };
    for p in [&a.json, &a.preview].into_iter().flatten() {
        crate::output::check_output_dir(p)?;
    }
    if a.suite {
        return suite(&a, &setup);
    }
    if let Some(p) = &a.plot {
        crate::output::check_output_dir(p)?;
    }
    let world = load_world(&a.world)?;
    let record = match &a.record {
        Some(dir) => Some(Recorder::create_with_columns(
            dir,
            &crate::cmd_run::settings_json(
                &format!("simulation {} seed {}", world.name, a.seed),
                &setup.method,
                &crate::cmd_decide::DecisionArgs {
                    rows: decision_params(a.policy).rows,
                    ..crate::cmd_decide::DecisionArgs::new(decision_params(a.policy).policy)
                },
                serde_json::json!({ "sim_policy": a.policy.name(), "seconds": a.seconds, "fps": a.fps }),
            ),
            &crate::pilot::RECORD_COLUMNS,
        )?),
        None => None,
    };
    eprintln!(
        "simulating {} for {} s with policy {} ({})",
        world.name,
        a.seconds,
        a.policy.name(),
        if a.policy == SimPolicy::Oracle {
            "ground truth".to_string()
        } else {
            describe(&setup.method)
        }
    );
    let o = simulate(&world, a.policy, &setup, record, a.preview.clone())?;
    print!("{}", table(std::slice::from_ref(&o)));
    if let Some(p) = &a.plot {
        write_plot(p, &world, &[&o])?;
    }
    if let Some(p) = &a.json {
        let j = serde_json::to_vec_pretty(&o)?;
        stereopilot_io::write_atomic(p, &j)?;
    }
    Ok(())
}

fn suite(a: &Args, setup: &Setup) -> Result<()> {
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    for w in &a.worlds {
        if sim::worlds::load(w).is_none() {
            let names: Vec<&str> = sim::worlds::names().collect();
            bail!(
                "--worlds: no bundled world `{w}` (bundled: {})",
                names.join(", ")
            );
        }
    }
    let worlds: Vec<World> = sim::worlds::bundled()
        .iter()
        .filter(|(name, _)| a.worlds.is_empty() || a.worlds.iter().any(|w| w == name))
        .map(|(name, text)| World::parse(name, text))
        .collect::<Result<_, _>>()?;
    let policies: Vec<SimPolicy> = if a.policies.is_empty() {
        SimPolicy::ALL.to_vec()
    } else {
        a.policies.clone()
    };
    let jobs: Vec<(usize, SimPolicy)> = (0..worlds.len())
        .flat_map(|w| policies.iter().map(move |&p| (w, p)))
        .collect();
    let bar = ProgressBar::new(jobs.len() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} ({msg})")
            .expect("valid template"),
    );
    bar.enable_steady_tick(Duration::from_millis(250));
    let results: Vec<Result<Outcome>> = jobs
        .par_iter()
        .map(|&(w, p)| {
            let r = simulate(&worlds[w], p, setup, None, None);
            bar.set_message(format!("{} {}", worlds[w].name, p.name()));
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let rows: Vec<Outcome> = results.into_iter().collect::<Result<_>>()?;
    print!("{}", table(&rows));
    if let Some(dir) = &a.plot {
        for w in &worlds {
            let runs: Vec<&Outcome> = rows.iter().filter(|o| o.world == w.name).collect();
            write_plot(&dir.join(format!("{}.png", w.name)), w, &runs)?;
        }
    }
    if let Some(p) = &a.json {
        let j = serde_json::to_vec_pretty(&rows)?;
        stereopilot_io::write_atomic(p, &j)?;
    }
    Ok(())
}
