//! `stereopilot demo`: the main job on data bundled in the binary, so it runs on a fresh
//! clone with nothing else installed.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use stereo::{Cost, DisparityRange, MatchParams, Mode, Window};
use stereopilot_io::{self as sio, Scene};

use avoid::Policy;

use crate::budget::{Budget, BudgetArgs};
use crate::cmd_decide::{DecisionArgs, decide_map, report};
use crate::cmd_eval::{SceneResult, score, table};
use crate::method::{Preset, describe};
use crate::output::write_picture;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder for the pictures.
    #[arg(long, default_value = "demo-out", value_name = "DIR")]
    pub out: PathBuf,
    #[command(flatten)]
    pub budget: BudgetArgs,
}

/// Tsukuba (Middlebury 2001), see data/tsukuba/SOURCE.txt for origin and citation.
fn tsukuba() -> Result<Scene> {
    let files: [&[u8]; 5] = [
        include_bytes!("../data/tsukuba/im0.png"),
        include_bytes!("../data/tsukuba/im1.png"),
        include_bytes!("../data/tsukuba/disp0GT.pfm"),
        include_bytes!("../data/tsukuba/mask0nocc.png"),
        include_bytes!("../data/tsukuba/calib.txt"),
    ];
    Scene::from_bytes("Tsukuba", files, Path::new("data/tsukuba"))
        .map_err(|e| crate::Internal(format!("bundled scene: {e}")).into())
}

pub fn run(a: Args) -> Result<()> {
    let scene = tsukuba()?;
    if a.out.exists() && !a.out.is_dir() {
        bail!("--out {}: not a folder", a.out.display());
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let range = DisparityRange::new(0, scene.calib.ndisp)?;
    let steer = DecisionArgs::new(Policy::Default);
    let sad = |mode, win| -> Result<MatchParams> {
        Ok(MatchParams {
            cost: Cost::Sad,
            window: Window::new(win)?,
            range,
            mode,
            ..Default::default()
        })
    };
    let with_range = |p: MatchParams| MatchParams { range, ..p };
    let methods = [
        ("balanced", with_range(Preset::Balanced.params())),
        ("quality", with_range(Preset::Quality.params())),
        ("dense-sad9", sad(Mode::Dense, 9)?),
        ("grid-sad9", sad(Mode::Grid, 9)?),
    ];
    let mut results = Vec::new();
    let mut decision = None;
    for (stem, params) in methods {
        let (result, map) = score(&scene, params, 1, crate::device::Device::Cpu)?;
        if decision.is_none() {
            decision = Some(decide_map(&map, range.max() as f32, &steer)?);
        }
        let color = a.out.join(format!("tsukuba-{stem}.png"));
        write_picture(&color, &map, &params, true)?;
        write_picture(
            &a.out.join(format!("tsukuba-{stem}-grey.png")),
            &map,
            &params,
            false,
        )?;
        crate::outln!("{}: wrote {}", describe(&params), color.display())?;
        results.push((describe(&params), result));
    }
    let truth = a.out.join("tsukuba-truth.png");
    sio::write_png_rgb(&truth, &sio::colorize(&scene.truth, range.max() as f32))?;
    crate::outln!("ground truth: wrote {}", truth.display())?;
    if let Some((outcome, byte)) = decision {
        crate::outln!(
            "\nsteering on the balanced map (policy {}):",
            steer.policy.as_str()
        )?;
        crate::out!("{}", report(&outcome, byte))?;
    }
    let rows: Vec<(&str, &SceneResult)> = results.iter().map(|(m, r)| (m.as_str(), r)).collect();
    crate::out!("{}", table("Tsukuba", &rows, false))?;
    simulation(&a.out, a.budget.budget())
}

/// A short closed-loop run in a bundled world: the plot of the path and a preview frame.
fn simulation(out: &std::path::Path, budget: Budget) -> Result<()> {
    use crate::cmd_sim::{Setup, SimPolicy, plan, write_plot};
    let world = crate::cmd_sim::load_world(DEMO_WORLD)?;
    let setup = Setup {
        seconds: DEMO_SECONDS,
        fps: 15.0,
        seed: 0,
        method: Preset::Steer.params(),
        threads: 1,
        device: crate::device::Device::Cpu,
        budget,
    };
    let preview = out.join("sim-preview.png");
    crate::outln!(
        "\nsimulating {DEMO_SECONDS} s in the `{}` world ({}), policy default with memory:",
        world.name,
        world.description
    )?;
    let f =
        plan(&world, SimPolicy::Default, &setup)?.run(None, Some(preview.clone()), None, None)?;
    let o = &f.outcome;
    let plot = out.join("sim-plot.png");
    write_plot(&plot, &world, &[o])?;
    crate::outln!(
        "{} frames, {} collisions, {:.2} m driven, closest {:.3} m, matching {:.2} ms per frame",
        o.frames,
        o.collisions,
        o.distance_m,
        o.min_clearance_m,
        f.match_ms
    )?;
    crate::outln!("wrote {} and {}", plot.display(), preview.display())?;
    Ok(())
}

/// The world and length of the demo's simulation.
const DEMO_WORLD: &str = "room";
const DEMO_SECONDS: f64 = 20.0;
