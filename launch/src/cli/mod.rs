//! `launch`'s command line ([`Cli`]): the run's own flags ([`RunOptions`]) or one of the other
//! commands ([`Command`]), and [`run`], which does what it says and gives the process's exit
//! code. `main.rs` only parses and calls [`run`].
//!
//! Exit codes: 0 the run completed; 1 it failed (a process died, I/O, or an agent was given up
//! after `max_restarts`, its robot left standing); 2 bad input (scenario, command line); 130
//! stopped by SIGINT, SIGTERM or SIGHUP (the recording and summary are written).

mod commands;

use crate::montecarlo::MonteCarloOptions;
use crate::offline::resim::ResimOptions;
use crate::run::options::RunOptions;
use clap::{Parser, Subcommand};
use commands::ReplayArgs;
use std::path::PathBuf;
use std::process::ExitCode;

/// `launch [FLAGS]` runs the formation; `launch COMMAND` does something else.
#[derive(Parser, Debug)]
#[command(
    name = "launch",
    version,
    about = "Runs a robot formation: the plant, one agent per robot and the scenario's clock over iceoryx2."
)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub run: RunOptions,
}

/// `launch`'s commands besides the run itself.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Feeds robot ID's recorded sensing samples, tick by tick, to a controller (no plant,
    /// lockstep) and compares its commands with the recorded ones: writes replay.csv, prints the
    /// first tick that differs and the largest difference. Exit 0 equal within --tolerance, 3
    /// different, 1 failed, 2 bad input.
    Replay(ReplayArgs),
    /// Reruns a recorded run in lockstep from its recorded scenario (start, gains, sensor seed)
    /// into a new run folder; with --agent or --set, also writes resim.json comparing the
    /// trajectories (per robot the largest deviation, the first tick over 1 mm, both settling times).
    Resim(ResimOptions),
    /// Writes robot ID's recorded ticks as JSON lines, for a test of a controller in process
    /// (`formation.testing`): first the run's configuration and the robot's params, then per tick
    /// its sensing sample as delivered and its command as sent (or null). Exit 0, 1 failed, 2 bad input.
    Export {
        /// The run folder (or its run.bin).
        run: PathBuf,
        /// The robot whose ticks are written.
        #[arg(long)]
        robot: u32,
        /// The file (written whole or not at all; default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Measures the cycle (iceoryx2 against Unix-socket baseline and floor), its hops, a payload
    /// sweep and a realtime run; prints a table, writes bench.json and bench.svg. Runs the
    /// `bench` binary beside `launch` with these arguments (`launch bench --help` lists them).
    #[command(disable_help_flag = true)]
    Bench {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
    /// Many lockstep runs from random initial poses: the share that settles, the settling times,
    /// and (three robots) whether the triangle flipped (Lemma 2). Writes montecarlo.json and
    /// settling.svg.
    Montecarlo(MonteCarloOptions),
    /// Rebuilds the CSVs, summary.json, the figures and run.mcap of a run folder from its run.bin
    /// alone.
    Report {
        /// The run folder.
        dir: PathBuf,
        /// Skip the figures.
        #[arg(long)]
        no_plots: bool,
        /// Skip run.mcap.
        #[arg(long)]
        no_mcap: bool,
    },
}

/// Does what the command line says; the process's exit code.
pub fn run(cli: Cli) -> ExitCode {
    match cli.command {
        Some(Command::Report { dir, no_plots, no_mcap }) => commands::report(&dir, !no_plots, !no_mcap),
        Some(Command::Replay(a)) => commands::replay(a),
        Some(Command::Resim(o)) => commands::resim(&o),
        Some(Command::Export { run, robot, out }) => commands::export(&run, robot, out.as_deref()),
        Some(Command::Bench { args }) => commands::bench(&args),
        Some(Command::Montecarlo(o)) => commands::montecarlo(&o),
        None => commands::run(&cli.run),
    }
}
