//! `launch resim RUN [--agent ID=PROGRAM]… [--set KEY=VALUE]…`: the recorded run again, in
//! lockstep, from its recorded scenario (formation, start, gains, sensor and its seed) into a new
//! run folder; changed, with `resim.json` comparing the two trajectories.

use crate::error::LaunchError;
use crate::run::RunOutcome;
use crate::run::plan::{AgentArg, Plan, RunOptions};
use crate::run_folder::recording::{Mode, RecordReader};
use crate::run_folder::summary::Tally;
use crate::run_folder::tables;
use scenario::Scenario;
use std::path::{Path, PathBuf};

/// A deviation of a robot's position beyond this counts as the trajectories parting, m.
pub const PARTED_M: f64 = 1e-3;

/// What to resimulate: `launch resim`'s arguments (each field's doc comment is its help).
#[derive(clap::Args, Debug, Clone)]
pub struct ResimOptions {
    /// The recorded run folder.
    pub run: PathBuf,
    /// The new run folder (default runs/<scenario>-<date>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Robot ID is driven by PROGRAM in the resimulation (repeatable), as in `launch --agent`.
    #[arg(long = "agent", value_name = "ID=PROGRAM")]
    pub agents: Vec<AgentArg>,
    /// A scenario key changed, with a dotted name: `--set gain=2`, `--set sensing.noise_std_m=0.01`
    /// (repeatable; VALUE is TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    #[arg(long, default_value = ipc::DEFAULT_DOMAIN)]
    pub domain: ipc::Domain,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Skip run.mcap.
    #[arg(long)]
    pub no_mcap: bool,
}

/// One robot in the comparison.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobotDeviation {
    pub robot: u32,
    /// The largest distance between the robot's recorded and resimulated positions, m.
    pub max_deviation_m: f64,
    pub max_deviation_tick: u64,
    /// The first tick the distance exceeds [`PARTED_M`]; `None` if never.
    pub first_tick_over_1mm: Option<u64>,
}

/// The comparison of a resimulation with its recording (`resim.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Comparison {
    pub original: String,
    pub resim: String,
    /// Ticks compared (those both recordings hold).
    pub ticks: u64,
    pub robots: Vec<RobotDeviation>,
    pub original_settling_time_s: Option<f64>,
    pub resim_settling_time_s: Option<f64>,
}

/// What the resimulation did.
#[derive(Debug)]
pub struct ResimOutcome {
    pub run: RunOutcome,
    /// With `--agent` or `--set`: the comparison, also written to `resim.json`.
    pub comparison: Option<Comparison>,
}

/// Sets the dotted `key` of `scenario` to `value` (a TOML value; a bare word is a string), through
/// the scenario's own parsing, so that an unknown key or a bad value is refused as in a file.
pub fn set_key(scenario: &Scenario, assignment: &str) -> Result<Scenario, LaunchError> {
    let bad = |why: String| LaunchError::BadReplay { flag: "--set", value: assignment.into(), why };
    let (key, value) = assignment.split_once('=').ok_or_else(|| bad("it is not KEY=VALUE".into()))?;
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let mut tree = toml::Value::try_from(scenario).map_err(|e| bad(format!("the scenario does not encode: {e}")))?;
    let mut at = &mut tree;
    let parts: Vec<&str> = key.trim().split('.').collect();
    for (k, part) in parts.iter().enumerate() {
        let last = k + 1 == parts.len();
        at = match at {
            toml::Value::Table(t) if last => {
                t.insert(part.to_string(), value.clone());
                break;
            }
            toml::Value::Table(t) => {
                t.entry(part.to_string()).or_insert_with(|| toml::Value::Table(Default::default()))
            }
            toml::Value::Array(a) => {
                let i: usize =
                    part.parse().map_err(|_| bad(format!("`{part}` is not an index of `{}`", parts[..k].join("."))))?;
                let len = a.len();
                let slot =
                    a.get_mut(i).ok_or_else(|| bad(format!("`{}` has {len} entries, from 0", parts[..k].join("."))))?;
                if last {
                    *slot = value.clone();
                    break;
                }
                slot
            }
            _ => return Err(bad(format!("`{}` holds a value, not keys", parts[..k].join(".")))),
        };
    }
    let mut changed: Scenario = tree.try_into().map_err(|e: toml::de::Error| bad(e.message().to_string()))?;
    changed.cpus = scenario.cpus.clone();
    changed.events = scenario.events;
    changed.validate()?;
    Ok(changed)
}

/// Runs the resimulation and, when something changed, the comparison.
pub fn resim(opts: &ResimOptions) -> Result<ResimOutcome, LaunchError> {
    let original = opts.run.join(tables::RUN_BIN);
    let header = RecordReader::open(&original)?.header().clone();
    let mut scenario = header.scenario.clone();
    for s in &opts.sets {
        scenario = set_key(&scenario, s)?;
    }
    let run_opts = RunOptions {
        mode: Mode::Lockstep,
        duration_s: None,
        out: opts.out.clone(),
        domain: opts.domain.clone(),
        quiet: true,
        no_plots: opts.no_plots,
        no_mcap: opts.no_mcap,
        agents: opts.agents.clone(),
        ..RunOptions::default()
    };
    let plan = Plan::from_scenario(scenario, &run_opts)?;
    let run = crate::run::run_plan(&plan)?;
    let changed = !opts.agents.is_empty() || !opts.sets.is_empty();
    let comparison = if changed {
        let c = compare(&opts.run, &run.dir)?;
        let json = serde_json::to_string_pretty(&c).unwrap_or_default();
        crate::report::write_atomic(&run.dir.join("resim.json"), format!("{json}\n").as_bytes())?;
        Some(c)
    } else {
        None
    };
    Ok(ResimOutcome { run, comparison })
}

/// Compares two run folders' trajectories tick by tick, reading both recordings as streams.
pub fn compare(original: &Path, resim: &Path) -> Result<Comparison, LaunchError> {
    let mut a = RecordReader::open(&original.join(tables::RUN_BIN))?;
    let mut b = RecordReader::open(&resim.join(tables::RUN_BIN))?;
    let n = a.header().scenario.robots.len().min(b.header().scenario.robots.len());
    let mut robots: Vec<RobotDeviation> = (1..=n as u32)
        .map(|robot| RobotDeviation { robot, max_deviation_m: 0.0, max_deviation_tick: 0, first_tick_over_1mm: None })
        .collect();
    let (mut ta, mut tb) = (Tally::new(a.header()), Tally::new(b.header()));
    let mut ticks = 0;
    while let (Some(fa), Some(fb)) = (a.next_frame()?, b.next_frame()?) {
        ticks += 1;
        ta.push(&fa);
        tb.push(&fb);
        for (d, (ra, rb)) in robots.iter_mut().zip(fa.robots.iter().zip(&fb.robots)) {
            let dist = (ra.pose.x_m - rb.pose.x_m).hypot(ra.pose.y_m - rb.pose.y_m);
            if dist > d.max_deviation_m {
                (d.max_deviation_m, d.max_deviation_tick) = (dist, fa.tick);
            }
            if dist > PARTED_M && d.first_tick_over_1mm.is_none() {
                d.first_tick_over_1mm = Some(fa.tick);
            }
        }
    }
    // The settling times over each whole recording (one may be longer).
    for (reader, tally) in [(&mut a, &mut ta), (&mut b, &mut tb)] {
        while let Some(f) = reader.next_frame()? {
            tally.push(&f);
        }
    }
    Ok(Comparison {
        original: original.display().to_string(),
        resim: resim.display().to_string(),
        ticks,
        robots,
        original_settling_time_s: ta.finish(a.header()).settling_time_s,
        resim_settling_time_s: tb.finish(b.header()).settling_time_s,
    })
}
