//! `stereopilot sim`: the run loop closed through the simulator: rendered pairs in, the
//! robot driven by the very bytes `run` would send.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use camera::replay::Recorder;
use indicatif::{ProgressBar, ProgressStyle};
use motor::NibbleOrder;
use pilot::simulate::{self, decision_params};
use pilot::{Options, RecordTap};
use rayon::prelude::*;
use sim::{SimConfig, Simulation, World};

use crate::budget::{Budget, BudgetArgs};
use crate::method::{MethodArgs, Preset, describe};
use crate::perception::Matching;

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

    /// The library's policy of the same name (`pilot::simulate` runs the simulations).
    fn library(self) -> simulate::SimPolicy {
        match self {
            SimPolicy::Seed => simulate::SimPolicy::Seed,
            SimPolicy::Default => simulate::SimPolicy::Default,
            SimPolicy::Oracle => simulate::SimPolicy::Oracle,
            SimPolicy::NoMemory => simulate::SimPolicy::NoMemory,
        }
    }

    fn name(self) -> &'static str {
        self.library().name()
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
    #[arg(long, conflicts_with_all = ["world", "policy", "record", "preview", "remote", "foxglove", "mcap", "ros2"])]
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
    #[command(flatten)]
    pub remote: crate::phone::RemoteArgs,
    #[command(flatten)]
    pub foxglove: crate::fox::FoxgloveArgs,
    #[command(flatten)]
    pub ros2: crate::ros::Ros2Args,
    /// Matching flags (default: --preset steer).
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub device: crate::device::DeviceArgs,
    #[command(flatten)]
    pub budget: BudgetArgs,
}

/// One finished simulation: everything in it depends on the world, the settings and the seed
/// only, never on the machine (the loop runs on simulated time), so the JSON of a run is the
/// same on any machine at any load. Matching times are kept apart, in [`Finished::match_ms`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct Outcome {
    pub world: String,
    pub policy: SimPolicy,
    pub collisions: usize,
    /// Simulated time of each collision, seconds (frame `round(t * fps)` of a recording).
    pub collision_times_s: Vec<f64>,
    pub distance_m: f64,
    pub min_clearance_m: f64,
    pub frames: u64,
    pub seconds: f64,
    /// FNV-1a of every pose on the path, bit for bit: two runs with the same digest drove
    /// the same path.
    pub path_digest: String,
    #[serde(skip)]
    pub summary: sim::Summary,
}

/// An outcome and the median matching milliseconds per frame it took on this machine.
pub struct Finished {
    pub outcome: Outcome,
    pub match_ms: f64,
}

/// Settings of one simulation besides the world and policy.
#[derive(Clone)]
pub struct Setup {
    pub seconds: f64,
    pub fps: f64,
    pub seed: u64,
    pub method: stereo::MatchParams,
    /// Matching threads of each simulation.
    pub threads: usize,
    /// Where each simulation matches (checked against `method` before any is planned).
    pub device: crate::device::Device,
    pub budget: Budget,
}

impl Setup {
    /// The memory one simulation of `world` needs: the simulation itself and the matcher for
    /// its frames (none for the oracle).
    fn memory(&self, world: &World, policy: SimPolicy) -> Result<(u64, (&'static str, u64))> {
        let config = self.config();
        let sim = Simulation::memory_estimate(world, &config)?;
        if policy == SimPolicy::Oracle {
            return Ok((sim, ("the simulation", sim)));
        }
        let (w, h) = (config.camera.width, config.camera.height);
        let e = stereo::Matcher::memory_estimate(&self.method, w, h, self.threads);
        let largest = if e.largest().1 > sim {
            e.largest()
        } else {
            ("the simulation", sim)
        };
        Ok((e.total().saturating_add(sim), largest))
    }

    fn config(&self) -> SimConfig {
        simulate::config(self.seconds, self.fps, self.seed)
    }
}

/// One simulation, built and checked (budget, start pose, matcher, memory), not yet run.
pub struct Planned {
    policy: SimPolicy,
    inner: simulate::Planned,
    /// The Foxglove tap, and whether to pace to real time for its live view.
    foxglove: Option<(crate::fox::Started, bool)>,
}

/// Builds one simulation and everything its loop needs; every refusal happens here, before
/// any file is written.
pub fn plan(world: &World, policy: SimPolicy, setup: &Setup) -> Result<Planned> {
    let (need, largest) = setup.memory(world, policy)?;
    setup.budget.check(
        &format!("simulating {} with policy {}", world.name, policy.name()),
        need,
        largest,
        "lower --seconds or --max-disp",
    )?;
    let inner = simulate::plan(
        world,
        policy.library(),
        setup.config(),
        setup.method.range.max() as f32,
        |width, height| {
            let mut m =
                Matching::new(setup.method, setup.threads, None, setup.budget).on(setup.device);
            m.prepare(width, height)?;
            Ok(crate::perception::with_test_faults(Box::new(m)))
        },
    )?;
    Ok(Planned {
        policy,
        inner,
        foxglove: None,
    })
}

/// A simulation someone watches or drives (`--remote`): paced to real time, with the
/// remote's command input and taps.
pub struct Live {
    pub command: pilot::CommandInput,
    pub taps: Vec<Box<dyn pilot::Tap>>,
}

impl Planned {
    /// Publishes to Foxglove too (with the true pose and the world); `real_time` paces the
    /// simulation to the wall clock, for watching it live.
    pub fn with_foxglove(mut self, tap: crate::fox::Started, real_time: bool) -> Self {
        self.foxglove = Some((tap, real_time));
        self
    }

    /// Runs the simulation through the run loop, on simulated time.
    pub fn run(
        self,
        record: Option<Recorder>,
        preview: Option<PathBuf>,
        interrupted: Option<Arc<AtomicBool>>,
        live: Option<Live>,
    ) -> Result<Finished> {
        let mut opts = Options::new(NibbleOrder::LeftRight);
        if let Some(r) = record {
            opts.taps.push(Box::new(RecordTap::new(r)));
        }
        if let Some(path) = preview {
            opts.taps.push(Box::new(crate::preview::tap(path)?));
        }
        if let Some(flag) = interrupted {
            opts.interrupted = flag;
        }
        let real_time = live.is_some();
        if let Some(live) = live {
            opts.command = Some(live.command);
            opts.taps.extend(live.taps);
        }
        let real_time = real_time || self.foxglove.as_ref().is_some_and(|f| f.1);
        let foxglove = self.foxglove.map(|f| f.0);
        let f = self.inner.run_watched(opts, real_time, |handle| {
            foxglove
                .map(|tap| tap.sim_tap(handle))
                .into_iter()
                .collect()
        })?;
        let summary = f.summary;
        Ok(Finished {
            outcome: Outcome {
                world: summary.world.clone(),
                policy: self.policy,
                collisions: summary.collisions,
                collision_times_s: summary.collision_points.iter().map(|c| c.time_s).collect(),
                distance_m: summary.distance_m,
                min_clearance_m: summary.min_clearance_m,
                frames: summary.frames,
                seconds: summary.seconds,
                path_digest: simulate::path_digest(&summary.path),
                summary,
            },
            match_ms: f.match_ms,
        })
    }
}

/// The largest world file read.
const MAX_WORLD_FILE: u64 = 64 << 20;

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
    // The whole file is parsed before its objects can be counted (at most
    // `World::MAX_OBJECTS`, a few MB of text): a larger file is refused unread.
    let len = std::fs::metadata(path)
        .with_context(|| format!("reading {}", path.display()))?
        .len();
    if len > MAX_WORLD_FILE {
        bail!(
            "{}: a world file of {} is too large (at most {}, room for {} objects)",
            path.display(),
            crate::budget::human(len),
            crate::budget::human(MAX_WORLD_FILE),
            World::MAX_OBJECTS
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
        "{:<11} {:<10} {:>10} {:>11} {:>12} {:>7}\n",
        "world", "policy", "collisions", "distance m", "clearance m", "frames"
    );
    for o in rows {
        s.push_str(&format!(
            "{:<11} {:<10} {:>10} {:>11.2} {:>12.3} {:>7}\n",
            o.world,
            o.policy.name(),
            o.collisions,
            o.distance_m,
            o.min_clearance_m,
            o.frames,
        ));
    }
    s
}

/// The matching time, on stderr: it is this machine's, not the simulation's.
fn timing_line(runs: &[Finished]) -> String {
    let mut ms: Vec<f64> = runs
        .iter()
        .filter(|f| f.outcome.policy != SimPolicy::Oracle)
        .map(|f| f.match_ms)
        .collect();
    ms.sort_by(f64::total_cmp);
    match ms.get(ms.len() / 2) {
        Some(m) => format!("matching: median {m:.2} ms per frame on this machine"),
        None => "matching: none (the oracle reads the true disparity)".into(),
    }
}

fn check_sim_settings(a: &Args) -> Result<()> {
    simulate::check(a.seconds, a.fps)
}

pub fn run(a: Args) -> Result<()> {
    if a.list {
        for (name, text) in sim::worlds::bundled() {
            let w = World::parse(name, text)?;
            crate::outln!("{name:<11} {}", w.description)?;
        }
        return Ok(());
    }
    check_sim_settings(&a)?;
    let mut method = a.method.clone();
    method.preset.get_or_insert(Preset::Steer);
    let setup = Setup {
        seconds: a.seconds,
        fps: a.fps,
        seed: a.seed,
        method: method.params(64)?,
        threads: a.method.threads_or_all_cores() as usize,
        device: a.device.device,
        budget: a.budget.budget(),
    };
    a.device.check()?;
    a.device.check_params(&setup.method)?;
    for p in [&a.json, &a.preview].into_iter().flatten() {
        crate::output::check_output(p)?;
    }
    if a.suite {
        return suite(&a, &setup);
    }
    if let Some(p) = &a.plot {
        crate::output::check_output(p)?;
    }
    if let Some(dir) = &a.record {
        Recorder::check(dir)?;
    }
    a.foxglove.check()?;
    let ros_robot = {
        let c = setup.config();
        crate::ros::Robot {
            top_speed_mps: c.robot.speed_per_step * 7.0,
            wheel_base_m: c.robot.wheel_base_m,
            camera: Some((
                c.camera.focal_px(),
                c.camera.cx(),
                c.camera.cy(),
                c.camera.baseline_m,
            )),
        }
    };
    a.ros2.check(&ros_robot)?;
    let world = load_world(&a.world)?;
    let mut planned = plan(&world, a.policy, &setup)?;
    let interrupted = Arc::new(AtomicBool::new(false));
    let caught = crate::safety::on_signals(Default::default(), interrupted.clone())?;
    let started = a.remote.start(&note)?;
    let (live, _remote) = match started {
        Some(s) => (
            Some(Live {
                command: s.command,
                taps: vec![s.tap],
            }),
            Some(s.server),
        ),
        None => (None, None),
    };
    // ROS 2 drives through the phone's command input when it is on too, else its own.
    let (live, ros_meter) = if a.ros2.ros2 {
        let mut live = live.unwrap_or_else(|| Live {
            command: Default::default(),
            taps: Vec::new(),
        });
        let meter = a.ros2.start(&ros_robot, &live.command, &note)?.map(|s| {
            let meter = s.meter();
            live.taps.push(s.tap());
            meter
        });
        (Some(live), meter)
    } else {
        (live, None)
    };
    let record = match &a.record {
        Some(dir) => Some(Recorder::create_with_columns(
            dir,
            &crate::cmd_run::settings_json(
                &format!("simulation {} seed {}", world.name, a.seed),
                &setup.method,
                &crate::cmd_decide::DecisionArgs {
                    rows: decision_params(a.policy.library()).rows,
                    ..crate::cmd_decide::DecisionArgs::new(
                        decision_params(a.policy.library()).policy,
                    )
                },
                serde_json::json!({ "sim_policy": a.policy.name(), "seconds": a.seconds, "fps": a.fps }),
            ),
            &pilot::RECORD_COLUMNS,
        )?),
        None => None,
    };
    note(&format!(
        "simulating {} for {} s with policy {} ({})",
        world.name,
        a.seconds,
        a.policy.name(),
        if a.policy == SimPolicy::Oracle {
            "ground truth".to_string()
        } else {
            describe(&setup.method)
        }
    ));
    let settings = crate::cmd_run::settings_json(
        &format!("simulation {} seed {}", world.name, a.seed),
        &setup.method,
        &crate::cmd_decide::DecisionArgs::new(decision_params(a.policy.library()).policy),
        serde_json::json!({ "sim_policy": a.policy.name(), "seconds": a.seconds, "fps": a.fps }),
    );
    let fox_meter = match a.foxglove.start(settings, &note)? {
        Some(s) => {
            let meter = s.meter();
            planned = planned.with_foxglove(s, a.foxglove.foxglove.is_some());
            Some(meter)
        }
        None => None,
    };
    let f = planned.run(record, a.preview.clone(), Some(interrupted), live)?;
    if let Some(m) = &fox_meter {
        note(&m.line());
    }
    if let Some(m) = &ros_meter {
        note(&m.line());
    }
    if let Some(sig) = caught.name() {
        note(&format!(
            "interrupted by {sig} after {:.1} simulated seconds",
            f.outcome.seconds
        ));
    }
    crate::out!("{}", table(std::slice::from_ref(&f.outcome)))?;
    note(&timing_line(std::slice::from_ref(&f)));
    if let Some(p) = &a.plot {
        write_plot(p, &world, &[&f.outcome])?;
    }
    if let Some(p) = &a.json {
        let j = serde_json::to_vec_pretty(&f.outcome)?;
        stereopilot_io::write_atomic(p, &j)?;
    }
    Ok(())
}

/// A line on stderr; a closed stderr is no reason to stop.
fn note(line: &str) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

fn suite(a: &Args, setup: &Setup) -> Result<()> {
    if let Some(dir) = &a.plot
        && dir.exists()
        && !dir.is_dir()
    {
        bail!(
            "--plot {}: with --suite, a folder (one map per world)",
            dir.display()
        );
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
    // As many simulations run at once as there are threads: all of them within the budget.
    let at_once = rayon::current_num_threads().min(jobs.len()).max(1) as u64;
    // The cores shared among them: one matching thread each where several run at once, so
    // the suite does not oversubscribe (the maps, and so the results, are the same on any
    // number of threads).
    let setup = &Setup {
        threads: (setup.threads / at_once as usize).max(1),
        ..setup.clone()
    };
    let mut largest = (0u64, ("nothing", 0u64));
    for &(w, p) in &jobs {
        let m = setup.memory(&worlds[w], p)?;
        if m.0 > largest.0 {
            largest = m;
        }
    }
    setup.budget.check(
        &format!("{at_once} simulations at once"),
        largest.0.saturating_mul(at_once),
        largest.1,
        "lower --seconds, or run fewer at once with RAYON_NUM_THREADS",
    )?;
    if let Some(dir) = &a.plot {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let bar = ProgressBar::new(jobs.len() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} ({msg})")
            .expect("valid template"),
    );
    bar.enable_steady_tick(Duration::from_millis(250));
    let results: Vec<Result<Finished>> = jobs
        .par_iter()
        .map(|&(w, p)| {
            let r =
                plan(&worlds[w], p, setup).and_then(|planned| planned.run(None, None, None, None));
            bar.set_message(format!("{} {}", worlds[w].name, p.name()));
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let done: Vec<Finished> = results.into_iter().collect::<Result<_>>()?;
    let rows: Vec<Outcome> = done.iter().map(|f| f.outcome.clone()).collect();
    crate::out!("{}", table(&rows))?;
    note(&timing_line(&done));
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
