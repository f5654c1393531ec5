//! `stereopilot eval`: a method scored on MiddEval3 scenes.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use stereo::synthetic::Alteration;
use stereo::{DisparityMap, MatchParams};
use stereopilot_io::{self as sio, Metrics, Scene};

use crate::budget::{BudgetArgs, check_matching};
use crate::device::{AnyMatcher, Device, DeviceArgs};
use crate::method::{MethodArgs, describe};
use crate::output::check_output;

fn parse_alteration(s: &str) -> Result<Alteration, String> {
    Alteration::parse(s)
        .ok_or_else(|| format!("{s:?}: expected gain=G (G >= 0), offset=O or vignette=S (0 to 1)"))
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// MiddEval3 scene folders (im0.png, im1.png, disp0GT.pfm, mask0nocc.png, calib.txt).
    #[arg(required = true, value_name = "SCENE_DIR")]
    pub scenes: Vec<PathBuf>,
    /// Change the right image before matching, as a camera with other exposure would:
    /// gain=0.7, offset=40 or vignette=0.45 (corners keep 55%).
    #[arg(long, value_name = "SPEC", value_parser = parse_alteration)]
    pub alter_right: Option<Alteration>,
    /// Also write the numbers as JSON here.
    #[arg(long, value_name = "OUT.json")]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub budget: BudgetArgs,
    #[command(flatten)]
    pub device: DeviceArgs,
}

/// One scene's result.
#[derive(Debug, Clone, Serialize)]
pub struct SceneResult {
    pub name: String,
    pub width: usize,
    pub height: usize,
    pub min_disp: u32,
    pub max_disp: u32,
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Milliseconds spent matching (not loading).
    pub ms: f64,
}

/// Matches one scene and scores it.
pub fn score(
    scene: &Scene,
    params: MatchParams,
    threads: u32,
    device: Device,
) -> Result<(SceneResult, DisparityMap)> {
    let (w, h) = (scene.left.width(), scene.left.height());
    let mut matcher = AnyMatcher::new(device, params, w, h, threads)
        .with_context(|| format!("scene {} ({w}x{h})", scene.name))?;
    let mut map = DisparityMap::new(w, h);
    let t = Instant::now();
    matcher.compute(&scene.left.view(), &scene.right.view(), &mut map)?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let metrics = sio::evaluate(&map, &scene.truth, &scene.mask);
    let result = SceneResult {
        name: scene.name.clone(),
        width: w,
        height: h,
        min_disp: params.range.min(),
        max_disp: params.range.max(),
        metrics,
        ms,
    };
    Ok((result, map))
}

#[derive(Serialize)]
struct Report<'a> {
    method: String,
    scenes: &'a [SceneResult],
    mean: Metrics,
    mean_ms: f64,
}

/// Formats results as a text table, one row per `(label, result)` plus a mean row when
/// `mean` is set; `first` names the label column.
pub fn table(first: &str, rows: &[(&str, &SceneResult)], mean: bool) -> String {
    let mut s = String::new();
    let lw = rows
        .iter()
        .map(|(l, _)| l.len())
        .chain([14, first.len()])
        .max()
        .unwrap_or(14);
    let _ = writeln!(
        s,
        "{:<lw$} {:>9} {:>7} | nonocc bad%: {:>5} {:>5} {:>5} {:>5} | all bad%: {:>5} {:>5} {:>5} {:>5} | {:>6} {:>6} {:>8}",
        first, "size", "disp", "0.5", "1", "2", "4", "0.5", "1", "2", "4", "avgerr", "dens%", "ms"
    );
    let row = |s: &mut String, name: &str, size: &str, disp: &str, m: &Metrics, ms: f64| {
        let b = |v: &[f64; 4]| v.map(|x| format!("{x:5.1}")).join(" ");
        let _ = writeln!(
            s,
            "{name:<lw$} {size:>9} {disp:>7} | {:>12} {} | {:>9} {} | {:>6.2} {:>6.1} {ms:>8.2}",
            "",
            b(&m.bad_nonocc),
            "",
            b(&m.bad_all),
            m.avg_err,
            m.density
        );
    };
    for (label, r) in rows {
        let size = format!("{}x{}", r.width, r.height);
        let disp = format!("{}..{}", r.min_disp, r.max_disp);
        row(&mut s, label, &size, &disp, &r.metrics, r.ms);
    }
    if mean && !rows.is_empty() {
        let all: Vec<Metrics> = rows.iter().map(|(_, r)| r.metrics).collect();
        let m = Metrics::mean(&all).expect("non-empty");
        let ms = rows.iter().map(|(_, r)| r.ms).sum::<f64>() / rows.len() as f64;
        row(&mut s, "mean", "", "", &m, ms);
    }
    s
}

pub fn run(a: Args) -> Result<()> {
    // Load and validate everything before the first match, so bad input fails fast.
    a.device.check()?;
    a.device.check_params(&a.method.params(64)?)?;
    if let Some(p) = &a.json {
        check_output(p)?;
    }
    let budget = a.budget.budget();
    let mut scenes = Vec::with_capacity(a.scenes.len());
    // The scenes stay loaded: two images and a mask of a byte, the truth of four per pixel.
    let mut loaded = 0u64;
    for dir in &a.scenes {
        let mut scene = Scene::load(dir)?;
        let (w, h) = (scene.left.width(), scene.left.height());
        if sio::scored_pixels(&scene.truth, &scene.mask) == 0 {
            bail!(
                "scene {}: no non-occluded pixel has a ground truth, so there is nothing to score",
                dir.display()
            );
        }
        loaded = loaded.saturating_add((w as u64).saturating_mul(h as u64).saturating_mul(7));
        if let Some(alt) = a.alter_right {
            scene.right = alt.apply(&scene.right);
        }
        let params = a.method.params(scene.calib.ndisp)?;
        params
            .validate_for(w, h)
            .with_context(|| format!("scene {}", dir.display()))?;
        a.device
            .check_params(&params)
            .with_context(|| format!("scene {}", dir.display()))?;
        check_matching(budget, &params, w, h, a.method.threads() as usize, loaded).with_context(
            || {
                format!(
                    "scene {} with the {} scene(s) before it",
                    dir.display(),
                    scenes.len()
                )
            },
        )?;
        scenes.push((scene, params));
    }
    let bar = ProgressBar::new(scenes.len() as u64).with_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}").expect("valid template"),
    );
    let mut results = Vec::with_capacity(scenes.len());
    for (scene, params) in &scenes {
        bar.set_message(scene.name.clone());
        results.push(score(scene, *params, a.method.threads(), a.device.device)?.0);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let method = describe(&scenes[0].1);
    crate::outln!("{method}")?;
    let rows: Vec<(&str, &SceneResult)> = results.iter().map(|r| (r.name.as_str(), r)).collect();
    crate::out!("{}", table("scene", &rows, results.len() > 1))?;
    if let Some(path) = &a.json {
        let all: Vec<Metrics> = results.iter().map(|r| r.metrics).collect();
        let report = Report {
            method,
            scenes: &results,
            mean: Metrics::mean(&all).expect("at least one scene"),
            mean_ms: results.iter().map(|r| r.ms).sum::<f64>() / results.len() as f64,
        };
        let json =
            serde_json::to_vec_pretty(&report).map_err(|e| crate::Internal(e.to_string()))?;
        sio::write_atomic(path, &json)?;
    }
    Ok(())
}
