//! `stereopilot decide`: a pair (or a disparity file) in, a steering decision and its motor
//! byte out.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use avoid::{DecisionParams, DisparityView, Outcome, Policy, RowBand};
use motor::{Command, NibbleOrder};
use stereo::DisparityMap;
use stereopilot_io as sio;

use crate::budget::BudgetArgs;
use crate::method::MethodArgs;
use crate::output::match_files;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Left image (PNG, PGM or PPM); omit with --disparity or --replay.
    #[arg(required_unless_present_any = ["disparity", "replay"], requires = "right")]
    pub left: Option<PathBuf>,
    /// Right image, the same size as the left.
    #[arg(conflicts_with = "disparity")]
    pub right: Option<PathBuf>,
    /// Decide from this disparity map (grey PFM, inf = invalid) instead of matching a pair;
    /// needs --max-disp, and takes no other matching flag.
    #[arg(long, value_name = "DISP.pfm", requires = "max_disp", conflicts_with_all = crate::method::MATCHING_FLAGS)]
    pub disparity: Option<PathBuf>,
    /// Decide on every pair of a recording (or a folder with left/ and right/) in turn, with
    /// one decider as `run` does: one line per pair, `sequence byte decision`.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["left", "disparity"])]
    pub replay: Option<PathBuf>,
    #[command(flatten)]
    pub decision: DecisionArgs,
    /// Print JSON: decision, byte, left, right, regions.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub method: MethodArgs,
    #[command(flatten)]
    pub budget: BudgetArgs,
}

/// Decision flags, shared with every command that steers.
#[derive(Debug, Clone, clap::Args)]
pub struct DecisionArgs {
    /// Steering policy: seed (the original rules) or default (ours: slows down, turns toward
    /// the freer side, hysteresis).
    #[arg(long, default_value = "default")]
    pub policy: Policy,
    /// A pixel is close when its disparity exceeds this fraction of the maximum disparity.
    #[arg(long, default_value_t = 0.8)]
    pub close: f32,
    /// Which nibble drives which motor: left-right (upper = left) or right-left.
    #[arg(long, default_value = "left-right")]
    pub order: NibbleOrder,
    /// The rows the decision looks at, as fractions of the height from the top, e.g.
    /// 0..0.7 to leave out the floor in front of a low camera.
    #[arg(long, value_name = "TOP..BOTTOM", default_value = "0..1", value_parser = parse_rows)]
    pub rows: RowBand,
    /// What the default policy does when it sees nothing valid: turn (in place) or stop.
    #[arg(long, value_enum, default_value = "turn")]
    pub when_blind: Blind,
}

/// The default policy's reaction to a blind view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Blind {
    Turn,
    Stop,
}

fn parse_rows(s: &str) -> Result<RowBand, String> {
    let bad = || format!("expected TOP..BOTTOM fractions such as 0..0.7, got `{s}`");
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let top: f32 = a.trim().parse().map_err(|_| bad())?;
    let bottom: f32 = b.trim().parse().map_err(|_| bad())?;
    if !(0.0 <= top && top < bottom && bottom <= 1.0) {
        return Err(format!("rows {s}: need 0 <= TOP < BOTTOM <= 1"));
    }
    Ok(RowBand { top, bottom })
}

impl DecisionArgs {
    /// The defaults of every steering command.
    pub fn new(policy: Policy) -> Self {
        Self {
            policy,
            close: 0.8,
            order: NibbleOrder::LeftRight,
            rows: RowBand::ALL,
            when_blind: Blind::Turn,
        }
    }

    pub fn params(&self) -> DecisionParams {
        DecisionParams {
            policy: self.policy,
            close_fraction: self.close,
            rows: self.rows,
            turn_when_blind: self.when_blind == Blind::Turn,
            ..Default::default()
        }
    }
}

/// The motor byte of a decision. The policies only give speeds in range; one that did not
/// would be stereopilot's fault (exit 1).
pub fn encode(outcome: &Outcome, order: NibbleOrder) -> Result<u8> {
    let c = Command::new(outcome.speeds.left.into(), outcome.speeds.right.into())
        .map_err(|e| crate::Internal(format!("policy gave an invalid speed: {e}")))?;
    Ok(c.encode(order))
}

/// Decides on one map and encodes the byte.
pub fn decide_map(map: &DisparityMap, max_disp: f32, args: &DecisionArgs) -> Result<(Outcome, u8)> {
    let mut decider = args.params().build()?;
    let view = DisparityView::new(map.as_slice(), map.width(), map.height(), max_disp)?;
    let outcome = decider.decide(&view)?;
    let byte = encode(&outcome, args.order)?;
    Ok((outcome, byte))
}

/// The human-readable report of a decision.
pub fn report(outcome: &Outcome, byte: u8) -> String {
    let mut s = format!(
        "decision: {}  byte 0x{byte:02x}  (left {:+}, right {:+})\n",
        outcome.decision.as_str(),
        outcome.speeds.left,
        outcome.speeds.right
    );
    s.push_str("region  columns     close%  nearest  valid%\n");
    let names = region_names(outcome.regions.len());
    for (name, r) in names.iter().zip(&outcome.regions) {
        let nearest = r.nearest.map_or("-".to_string(), |d| format!("{d:.1}"));
        s.push_str(&format!(
            "{name:<7} {:>4}..{:<4} {:>7.1} {nearest:>8} {:>7.1}{}\n",
            r.columns.start,
            r.columns.end,
            100.0 * r.close_share,
            100.0 * r.valid_share,
            if r.close { "  close" } else { "" }
        ));
    }
    s
}

fn region_names(n: usize) -> Vec<String> {
    if n == 3 {
        vec!["left".into(), "center".into(), "right".into()]
    } else {
        (0..n).map(|i| format!("r{i}")).collect()
    }
}

pub fn json(outcome: &Outcome, byte: u8) -> serde_json::Value {
    serde_json::json!({
        "decision": outcome.decision.as_str(),
        "byte": format!("0x{byte:02x}"),
        "left": outcome.speeds.left,
        "right": outcome.speeds.right,
        "regions": outcome.regions,
    })
}

/// `--replay`: every pair in turn through one matcher and one decider.
fn replay(dir: &std::path::Path, a: &Args) -> Result<()> {
    use pilot::Perception as _;
    let params = a.method.params(64)?;
    let mut decider = a.decision.params().build()?;
    let mut source = camera::replay::open_replay(dir, camera::Pacing::Fastest)?;
    let mut matching = crate::perception::Matching::new(
        params,
        a.method.threads() as usize,
        None,
        a.budget.budget(),
    );
    let max = params.range.max() as f32;
    while let Some(pair) = source.next_pair(std::time::Duration::from_secs(5))? {
        matching.perceive(&pair)?;
        let map = matching.map();
        let view = DisparityView::new(map.as_slice(), map.width(), map.height(), max)?;
        let outcome = decider.decide(&view)?;
        let byte = encode(&outcome, a.decision.order)?;
        if a.json {
            let mut j = json(&outcome, byte);
            j["sequence"] = pair.sequence().into();
            crate::outln!("{j}")?;
        } else {
            crate::outln!(
                "{} 0x{byte:02x} {}",
                pair.sequence(),
                outcome.decision.as_str()
            )?;
        }
    }
    Ok(())
}

pub fn run(a: Args) -> Result<()> {
    a.decision.params().validate()?;
    if let Some(dir) = &a.replay {
        return replay(dir, &a);
    }
    let (map, max_disp) = match (&a.disparity, &a.left, &a.right) {
        (Some(path), _, _) => {
            // The samples are the file: its bytes, then as many again decoded.
            let len = std::fs::metadata(path)
                .with_context(|| format!("reading {}", path.display()))?
                .len();
            let what = format!("reading {}", path.display());
            let need = len.saturating_mul(2);
            a.budget.budget().check(
                &what,
                need,
                ("the disparity samples", need),
                "use a smaller map",
            )?;
            let map = sio::read_pfm_disparity(path)?;
            let max = a.method.max_disp.context("--disparity needs --max-disp")?;
            (map, max as f32)
        }
        (None, Some(l), Some(r)) => {
            let params = a.method.params(64)?;
            let (map, _) = match_files(l, r, params, a.method.threads(), a.budget.budget())?;
            (map, params.range.max() as f32)
        }
        _ => bail!("give LEFT and RIGHT images, or --disparity DISP.pfm"),
    };
    let (outcome, byte) = decide_map(&map, max_disp, &a.decision)?;
    if a.json {
        crate::outln!("{}", json(&outcome, byte))?;
    } else {
        crate::out!("{}", report(&outcome, byte))?;
    }
    Ok(())
}
