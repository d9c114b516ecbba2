//! What each of `launch`'s commands does with its arguments: calls the library, says what came of
//! it on stdout (errors on stderr) and turns it into the process's exit code.

use crate::error::LaunchError;
use crate::montecarlo::MonteCarloOptions;
use crate::offline::resim::ResimOptions;
use crate::run::options::RunOptions;
use crate::run_folder::tables::summary_text;
use std::path::PathBuf;
use std::process::ExitCode;

/// `launch replay`'s arguments.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The run folder whose run.bin is replayed.
    pub run: PathBuf,
    /// The robot and its controller: `ID=PROGRAM` (split like shell words; the launcher appends
    /// `--id ID --domain D`), or `ID` alone for our agent.
    #[arg(long, value_name = "ID[=PROGRAM]")]
    pub agent: String,
    /// The largest difference per wheel, m/s, still counted equal (default 0: bit for bit).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub tolerance: f64,
    /// Where replay.csv goes (default RUN/replay.csv).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The iceoryx2 domain the controller runs in (default `replay-<pid>`).
    #[arg(long)]
    pub domain: Option<ipc::Domain>,
}

/// Exit code 2 for bad input, 1 for any other failure.
fn failure(e: &LaunchError) -> ExitCode {
    if e.is_bad_input() { ExitCode::from(2) } else { ExitCode::FAILURE }
}

/// `launch [FLAGS]`: the run, its summary, and why it failed if it did.
pub(super) fn run(opts: &RunOptions) -> ExitCode {
    match crate::run::run(opts) {
        Ok(outcome) => {
            if outcome.interrupted {
                crate::say!("interrupted: the run was stopped before its last tick");
            }
            crate::say!("{}", summary_text(&outcome.summary, &outcome.dir));
            // A file of the run folder that could not be written: said, exit 1 (`launch report` makes it
            // later); one that a termination request left unwritten is said too, and the exit is 130.
            outcome
                .unwritten
                .iter()
                .for_each(|u| eprintln!("launch: {}{u}", if u.is_interrupted() { "" } else { "error: " }));
            if outcome.unwritten.iter().any(|u| !u.is_interrupted()) {
                ExitCode::FAILURE
            } else if outcome.interrupted || !outcome.unwritten.is_empty() {
                ExitCode::from(130)
            } else if let Some(robots) = given_up(&outcome.summary) {
                eprintln!(
                    "launch: error: gave up agent {robots} after max_restarts restarts: its robot stood still from then on (the run folder is complete)"
                );
                ExitCode::FAILURE
            } else if !outcome.summary.not_driven_at_end.is_empty() {
                let robots: Vec<String> = outcome.summary.not_driven_at_end.iter().map(u32::to_string).collect();
                eprintln!(
                    "launch: error: robot {} was not driven by its controller over the run's last second (fewer than half of its commands fresh; poses.csv says which were held, stopped or rejected)",
                    robots.join(", ")
                );
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("launch: error: {e}");
            failure(&e)
        }
    }
}

/// The robots whose agent the launcher gave up ("2" or "2, 3"), if any.
fn given_up(s: &crate::run_folder::tables::Summary) -> Option<String> {
    let robots: Vec<String> =
        s.given_up.iter().enumerate().filter(|(_, g)| **g > 0).map(|(i, _)| (i + 1).to_string()).collect();
    (!robots.is_empty()).then(|| robots.join(", "))
}

/// `launch report DIR`: the rebuilt folder's summary.
pub(super) fn report(dir: &std::path::Path, plots: bool, mcap: bool) -> ExitCode {
    match crate::report::rebuild(dir, plots, mcap) {
        Ok(out) => {
            if out.truncated {
                crate::say!(
                    "note: run.bin ends inside a frame (the launcher was killed); read the {} frames before it",
                    out.frames
                );
            }
            crate::say!("{}", summary_text(&out.summary, dir));
            out.unwritten.iter().for_each(|u| eprintln!("launch report: {u}"));
            if out.unwritten.iter().any(|u| !u.is_interrupted()) {
                ExitCode::FAILURE
            } else if out.unwritten.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(130)
            }
        }
        Err(e) if e.is_interrupted() => {
            eprintln!("launch report: {e}");
            ExitCode::from(130)
        }
        Err(e) => {
            eprintln!("launch report: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `launch replay`: how the controller's commands compare with the recorded ones.
pub(super) fn replay(a: ReplayArgs) -> ExitCode {
    use crate::offline::replay::{EXIT_DIFFERS, ReplayOptions};
    let (id, program) = match a.agent.split_once('=') {
        Some((id, p)) => (id, Some(p)),
        None => (a.agent.as_str(), None),
    };
    let bad = |why: &str| {
        eprintln!("launch replay: `--agent {}`: {why}", a.agent);
        ExitCode::from(2)
    };
    let Ok(robot) = id.trim().parse::<u32>() else {
        return bad("it is not ID or ID=PROGRAM (for example 2, or '2=python3 my_agent.py')");
    };
    let program = match program.map(shlex::split) {
        None => None,
        Some(Some(argv)) if !argv.is_empty() => Some(argv),
        Some(_) => return bad("PROGRAM is empty or not valid shell words"),
    };
    let domain = match a.domain {
        Some(d) => d,
        None => match ipc::Domain::new(&format!("replay-{}", std::process::id())) {
            Ok(d) => d,
            Err(e) => return bad(&e.to_string()),
        },
    };
    let opts = ReplayOptions { run: a.run, robot, program, tolerance: a.tolerance, out: a.out, domain };
    match crate::offline::replay::replay(&opts) {
        Ok(o) => {
            let largest = o.largest.map_or("none".to_string(), |(t, d)| format!("{d:e} m/s at tick {t}"));
            crate::say!(
                "replayed robot {robot}: {} ticks, {} with a recorded command; largest difference {largest}",
                o.ticks,
                o.compared
            );
            match o.first_difference {
                Some((t, d)) => crate::say!("first difference over {} m/s: tick {t} ({d:e} m/s)", opts.tolerance),
                None => crate::say!("equal within {} m/s", opts.tolerance),
            }
            crate::say!("wrote {}", o.csv.display());
            if o.interrupted {
                ExitCode::from(130)
            } else if o.equal() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(EXIT_DIFFERS)
            }
        }
        Err(e) => {
            eprintln!("launch replay: {e}");
            failure(&e)
        }
    }
}

/// `launch resim`: the new run's summary and, when something changed, the comparison.
pub(super) fn resim(opts: &ResimOptions) -> ExitCode {
    match crate::offline::resim::resim(opts) {
        Ok(o) => {
            crate::say!("{}", summary_text(&o.run.summary, &o.run.dir));
            if let Some(c) = &o.comparison {
                for r in &c.robots {
                    let over = r.first_tick_over_1mm.map_or("never".to_string(), |t| format!("from tick {t}"));
                    crate::say!(
                        "robot {}: largest deviation {:.6} m at tick {}; over 1 mm {over}",
                        r.robot,
                        r.max_deviation_m,
                        r.max_deviation_tick
                    );
                }
                let s = |t: Option<f64>| t.map_or("never".to_string(), |t| format!("{t:.2} s"));
                crate::say!(
                    "settling: {} recorded, {} resimulated; wrote {}",
                    s(c.original_settling_time_s),
                    s(c.resim_settling_time_s),
                    o.run.dir.join("resim.json").display()
                );
            }
            if o.run.interrupted { ExitCode::from(130) } else { ExitCode::SUCCESS }
        }
        Err(e) => {
            eprintln!("launch resim: {e}");
            failure(&e)
        }
    }
}

/// `launch export`: the robot's ticks as JSON lines.
pub(super) fn export(run: &std::path::Path, robot: u32, out: Option<&std::path::Path>) -> ExitCode {
    match crate::offline::samples::export(run, robot, out) {
        Ok(e) => {
            if e.truncated {
                eprintln!("launch export: note: run.bin ends inside a frame; wrote the {} ticks before it", e.ticks);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("launch export: {e}");
            failure(&e)
        }
    }
}

/// `launch bench ARGS`: the benchmark is its own binary, `bench`, beside this one.
pub(super) fn bench(args: &[std::ffi::OsString]) -> ExitCode {
    use std::os::unix::process::CommandExt;
    let path = crate::supervision::children::bin_dir().join("bench");
    let e = std::process::Command::new(&path).args(args).exec();
    eprintln!(
        "launch bench: cannot run {}: {e} (the benchmark is outside the default build: `cargo build --release -p bench`)",
        path.display()
    );
    ExitCode::FAILURE
}

/// `launch montecarlo`: the study's summary line and its files.
pub(super) fn montecarlo(opts: &MonteCarloOptions) -> ExitCode {
    match crate::montecarlo::run_montecarlo(opts) {
        Ok(r) => {
            crate::say!("{}", crate::montecarlo::summary_line(&r));
            crate::say!(
                "wrote {} and {}",
                opts.out.join("montecarlo.json").display(),
                opts.out.join("settling.svg").display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("launch montecarlo: {e}");
            failure(&e)
        }
    }
}
