//! `launch`: runs the formation (default), or `launch report DIR` rebuilds a run folder.
//!
//! Exit codes: 0 the run completed; 1 it failed (a process died, I/O, or an agent was given up
//! after `max_restarts`, its robot left standing); 2 bad input (scenario, command line); 130
//! stopped by SIGINT, SIGTERM or SIGHUP (the recording and summary are written).

use clap::{Parser, Subcommand};
use launch::run::plan::{FaultArg, KillArg};
use launch::{LaunchError, Mode, RunOptions};
use scenario::RestartPolicy;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "launch",
    version,
    about = "Runs a robot formation: the plant, one agent per robot and the scenario's clock over iceoryx2."
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Args, Debug)]
#[command(group(clap::ArgGroup::new("remote_access").args(["key_file", "users"])))]
struct RunArgs {
    /// Scenario file (TOML); the built-in paper scenario (scenarios/default.toml) if not given.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// realtime: one tick every 1/rate_hz s of wall time; lockstep: as fast as the processes allow.
    #[arg(long, value_enum, default_value_t = Mode::Realtime)]
    mode: Mode,
    /// Simulated seconds to run (overrides the scenario's duration_s).
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Run folder (created if missing); default runs/<scenario>-<date>-<time>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Names the run's iceoryx2 prefix; runs in different domains never meet.
    #[arg(long, default_value = ipc::DEFAULT_DOMAIN)]
    domain: ipc::Domain,
    /// No live status line.
    #[arg(long)]
    quiet: bool,
    /// Skip the figures (errors.svg, trajectories.svg, wheels.svg and their PNGs).
    #[arg(long)]
    no_plots: bool,
    /// Restart an agent that exits: on-failure (non-zero exit or signal), always, never
    /// (overrides the scenario's `restart`, default on-failure).
    #[arg(long, value_parser = clap::value_parser!(RestartPolicy))]
    restart: Option<RestartPolicy>,
    /// Restarts per robot before giving up (overrides `max_restarts`, default 10).
    #[arg(long)]
    max_restarts: Option<u32>,
    /// Seconds between an agent's exit and its restart (overrides `restart_backoff_s`, default 0.1).
    #[arg(long, allow_hyphen_values = true)]
    restart_backoff: Option<f64>,
    /// Fault injection: SIGKILL agent ID when tick TICK starts, as in `--kill 2@100` (repeatable).
    #[arg(long, value_name = "ID@TICK")]
    kill: Vec<KillArg>,
    /// CPUs every process of the run may use: `auto` (all on one core, measured fastest for the
    /// sequential cycle), or a list such as `1` or `0,2-3` (overrides the scenario's `cpus`).
    #[arg(long, value_name = "LIST|auto")]
    cpus: Option<scenario::cpus::Cpus>,
    /// Run every process under SCHED_FIFO at this priority (1–99) where permitted; a message and
    /// the normal scheduler where not.
    #[arg(long, value_name = "N")]
    rt_priority: Option<u32>,
    /// Fault injection: agent ID misbehaves from tick TICK on (KIND `nan`: NaN wheel speeds,
    /// `impostor`: commands stamped with the next robot's id), as in `--fault 2:nan@100`
    /// (repeatable, one per robot). The plant refuses such commands.
    #[arg(long, value_name = "ID:KIND@TICK")]
    fault: Vec<FaultArg>,
    /// Robot ID is driven by PROGRAM instead of our agent, as in
    /// `--agent '2=python3 examples/python/paper_agent.py'` (repeatable; split like shell words;
    /// the launcher appends `--id ID --domain D`; overrides the scenario's `agent` key).
    #[arg(long, value_name = "ID=PROGRAM")]
    agent: Vec<launch::run::plan::AgentArg>,
    /// The plant's model is PROGRAM, a simulator of one's own, as in
    /// `--plant-model 'python3 examples/python/kinematic_model.py'` (split like shell words; the
    /// launcher appends `--domain D`; sets `[plant] model = "external"` and its `program`).
    #[arg(long, value_name = "PROGRAM")]
    plant_model: Option<launch::run::plan::ProgramArg>,
    /// Robot ID's controller gets parameter KEY = VALUE (TOML; a bare word is a string), as in
    /// `--param 2.damping=0.3` (repeatable; overrides the scenario's `[[robots]] params`). The
    /// agent gets its robot's parameters as `--params JSON`.
    #[arg(long, value_name = "ID.KEY=VALUE")]
    param: Vec<launch::run::plan::ParamArg>,
    /// Seconds the plant and the agents may take to connect before tick 0 (default 10; 0.1 to
    /// 3600): a controller with a slow start (a heavy import) needs more.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    connect_timeout: Option<f64>,
    /// Seconds an agent that is alive may answer nothing before it is killed as hung (SIGKILL)
    /// and restarted by the restart policy (overrides `hang_timeout_s`, default 2).
    #[arg(long, allow_hyphen_values = true)]
    hang_timeout: Option<f64>,
    /// Skip run.mcap (the run for Foxglove).
    #[arg(long)]
    no_mcap: bool,
    /// Serve the run live to Foxglove over a WebSocket at ADDR (HOST:PORT, default
    /// 127.0.0.1:8765; port 0 picks a free one). The address must be free, or the run does not start.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = launch::viz::live::DEFAULT_LIVE_ADDR)]
    live: Option<String>,
    /// What the log times of run.mcap and the live view count from: sim (simulation time from 0,
    /// which the Foxglove app shows as 1970) or wall (from the run's wall-clock start).
    #[arg(long, value_enum, default_value_t = launch::run::plan::LogTimeArg::Sim)]
    log_time: launch::run::plan::LogTimeArg,
    /// Agents on other hosts: these robots' agents join through the Zenoh bridge, for example
    /// `--remote 2,3` (needs --listen, and --key-file or --users).
    #[arg(long, value_delimiter = ',', requires_all = ["listen", "remote_access"])]
    remote: Vec<u32>,
    /// With --remote: where the bridge listens for the other hosts, tcp/ADDR:PORT or tls/ADDR:PORT
    /// (repeatable).
    #[arg(long, requires = "remote")]
    listen: Vec<String>,
    /// With --remote: the key file every host's bridge holds (one line USER:PASSWORD, mode 600);
    /// every holder of it is trusted fully.
    #[arg(long, requires = "remote", conflicts_with = "users")]
    key_file: Option<PathBuf>,
    /// With --remote, instead of --key-file: who may join, one line USER:PASSWORD:ROBOTS per host
    /// (mode 600); each host's bridge holds its own USER:PASSWORD and may drive its robots only.
    #[arg(long, requires = "remote")]
    users: Option<PathBuf>,
    /// With --remote: seconds to wait for the remote agents before tick 0 (default 30).
    #[arg(long, requires = "remote", allow_hyphen_values = true)]
    join_timeout: Option<f64>,
    /// With --remote: the Zenoh link lease, s (default 3): a host silent this long is gone.
    #[arg(long, requires = "remote", allow_hyphen_values = true)]
    lease: Option<f64>,
    /// With --remote and --listen tls/ADDR:PORT: the certificate (PEM) of the CA that signed every
    /// host's certificate.
    #[arg(long, requires = "remote")]
    tls_ca: Option<PathBuf>,
    /// With --listen tls/…: the run's host's certificate (PEM), naming the address the others
    /// connect to.
    #[arg(long, requires = "remote")]
    tls_cert: Option<PathBuf>,
    /// With --listen tls/…: the run's host's private key (PEM), mode 600.
    #[arg(long, requires = "remote")]
    tls_key: Option<PathBuf>,
    /// With --listen tls/…: mutual TLS, every joining host presents a certificate the CA signed
    /// (with --users, one whose common name is its user name).
    #[arg(long, requires = "remote")]
    mtls: bool,
    /// How iceoryx2 events wake the processes: socket (unix datagrams, iceoryx2's default; every
    /// iceoryx2 client can join) or futex (a futex word in shared memory: fewer system calls, no
    /// polling; only this system's Rust processes can join). Overrides the scenario's `events`.
    #[arg(long, value_name = "socket|futex")]
    events: Option<ipc::EventKind>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Feeds robot ID's recorded sensing samples, tick by tick, to a controller (no plant,
    /// lockstep) and compares its commands with the recorded ones: writes replay.csv, prints the
    /// first tick that differs and the largest difference. Exit 0 equal within --tolerance, 3
    /// different, 1 failed, 2 bad input.
    Replay(ReplayArgs),
    /// Reruns a recorded run in lockstep from its recorded scenario (start, gains, sensor seed)
    /// into a new run folder; with --agent or --set, also writes resim.json comparing the
    /// trajectories (per robot the largest deviation, the first tick over 1 mm, both settling times).
    Resim(ResimArgs),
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
    Montecarlo {
        #[arg(long, default_value_t = 100)]
        runs: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Base scenario (formation, gains); the paper's if not given.
        #[arg(long)]
        scenario: Option<PathBuf>,
        #[arg(long, default_value = "montecarlo")]
        out: PathBuf,
        /// Runs at once (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Initial axle mid-points uniform in [-B, B]² m.
        #[arg(long = "box", default_value_t = 4.0)]
        box_half: f64,
        /// Override the control rate, Hz.
        #[arg(long)]
        rate: Option<f64>,
        /// Override the wheel limit v_m, m/s (a large value: no saturation).
        #[arg(long)]
        max_wheel_speed: Option<f64>,
        /// Override the simulated seconds of each run.
        #[arg(long)]
        duration: Option<f64>,
        /// Run only these indices of the seeded sequence (for example the runs that flipped in
        /// another case), instead of 0..runs.
        #[arg(long, value_delimiter = ',')]
        only: Vec<usize>,
        /// Sensor noise σ per displacement component, m (`[sensing] noise_std_m`).
        #[arg(long, allow_hyphen_values = true)]
        noise: Option<f64>,
        /// Sensor delay, ticks (`[sensing] delay_ticks`).
        #[arg(long)]
        delay: Option<u32>,
        /// Probability that a neighbour is missing from a sample (`[sensing] dropout`).
        #[arg(long, allow_hyphen_values = true)]
        dropout: Option<f64>,
        /// The plant model: kinematic or dynamic (`[plant] model`).
        #[arg(long)]
        plant: Option<scenario::PlantModel>,
    },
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

/// `launch replay`'s arguments.
#[derive(clap::Args, Debug)]
struct ReplayArgs {
    /// The run folder whose run.bin is replayed.
    run: PathBuf,
    /// The robot and its controller: `ID=PROGRAM` (split like shell words; the launcher appends
    /// `--id ID --domain D`), or `ID` alone for our agent.
    #[arg(long, value_name = "ID[=PROGRAM]")]
    agent: String,
    /// The largest difference per wheel, m/s, still counted equal (default 0: bit for bit).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    tolerance: f64,
    /// Where replay.csv goes (default RUN/replay.csv).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The iceoryx2 domain the controller runs in (default `replay-<pid>`).
    #[arg(long)]
    domain: Option<ipc::Domain>,
}

/// `launch resim`'s arguments.
#[derive(clap::Args, Debug)]
struct ResimArgs {
    /// The recorded run folder.
    run: PathBuf,
    /// The new run folder (default runs/<scenario>-<date>-<time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Robot ID is driven by PROGRAM in the resimulation (repeatable), as in `launch --agent`.
    #[arg(long, value_name = "ID=PROGRAM")]
    agent: Vec<launch::run::plan::AgentArg>,
    /// A scenario key changed, with a dotted name: `--set gain=2`, `--set sensing.noise_std_m=0.01`
    /// (repeatable; VALUE is TOML).
    #[arg(long, value_name = "KEY=VALUE")]
    set: Vec<String>,
    #[arg(long, default_value = ipc::DEFAULT_DOMAIN)]
    domain: ipc::Domain,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
    /// Skip run.mcap.
    #[arg(long)]
    no_mcap: bool,
}

fn main() -> ExitCode {
    // `launch … | head`: a closed standard output must not end the run (its children and shared
    // memory would be left to the kernel): writes to it fail with EPIPE, which `say!` ignores.
    // SAFETY: setting a signal's disposition before any thread is started.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_IGN) };
    ipc::catch_termination_and_hangup();
    let cli = Cli::parse();
    ipc::cli::quiet_iceoryx2();
    match cli.command {
        Some(Command::Report { dir, no_plots, no_mcap }) => report(&dir, !no_plots, !no_mcap),
        Some(Command::Replay(a)) => replay(a),
        Some(Command::Resim(a)) => resim(a),
        Some(Command::Export { run, robot, out }) => export(&run, robot, out.as_deref()),
        Some(Command::Bench { args }) => bench(&args),
        Some(Command::Montecarlo {
            runs,
            seed,
            scenario,
            out,
            jobs,
            box_half,
            rate,
            max_wheel_speed,
            duration,
            only,
            noise,
            delay,
            dropout,
            plant,
        }) => {
            let jobs = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));
            montecarlo(&launch::montecarlo::MonteCarloOptions {
                runs,
                seed,
                scenario,
                out,
                jobs,
                box_half_m: box_half,
                rate_hz: rate,
                max_wheel_speed,
                duration_s: duration,
                progress: true,
                only,
                noise_std_m: noise,
                delay_ticks: delay,
                dropout,
                plant,
            })
        }
        None => run(cli.run),
    }
}

/// Exit code 2 for bad input, 1 for any other failure.
fn failure(e: &LaunchError) -> ExitCode {
    if e.is_bad_input() { ExitCode::from(2) } else { ExitCode::FAILURE }
}

fn run(a: RunArgs) -> ExitCode {
    let opts = RunOptions {
        scenario: a.scenario,
        mode: a.mode,
        duration_s: a.duration,
        out: a.out,
        domain: a.domain,
        status: !a.quiet,
        plots: !a.no_plots,
        restart: a.restart,
        max_restarts: a.max_restarts,
        restart_backoff_s: a.restart_backoff,
        hang_timeout_s: a.hang_timeout,
        kills: a.kill,
        cpus: a.cpus,
        rt_priority: a.rt_priority,
        faults: a.fault,
        agents: a.agent,
        plant_model: a.plant_model.map(|p| p.0),
        params: a.param,
        connect_timeout_s: a.connect_timeout,
        mcap: !a.no_mcap,
        live: a.live,
        log_time: a.log_time,
        remote: remote_options(
            a.remote,
            a.listen,
            a.key_file,
            a.users,
            a.join_timeout,
            a.lease,
            scenario::tls::TlsFiles { ca: a.tls_ca, cert: a.tls_cert, key: a.tls_key, mtls: a.mtls },
        ),
        events: a.events,
    };
    match launch::run(&opts) {
        Ok(outcome) => {
            if outcome.interrupted {
                launch::say!("interrupted: the run was stopped before its last tick");
            }
            launch::say!("{}", launch::run_folder::tables::summary_text(&outcome.summary, &outcome.dir));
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
fn given_up(s: &launch::run_folder::tables::Summary) -> Option<String> {
    let robots: Vec<String> =
        s.given_up.iter().enumerate().filter(|(_, g)| **g > 0).map(|(i, _)| (i + 1).to_string()).collect();
    (!robots.is_empty()).then(|| robots.join(", "))
}

fn report(dir: &std::path::Path, plots: bool, mcap: bool) -> ExitCode {
    match launch::report::rebuild(dir, plots, mcap) {
        Ok(out) => {
            if out.truncated {
                launch::say!(
                    "note: run.bin ends inside a frame (the launcher was killed); read the {} frames before it",
                    out.frames
                );
            }
            launch::say!("{}", launch::run_folder::tables::summary_text(&out.summary, dir));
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

fn replay(a: ReplayArgs) -> ExitCode {
    use launch::offline::replay::{EXIT_DIFFERS, ReplayOptions};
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
    match launch::offline::replay::replay(&opts) {
        Ok(o) => {
            let largest = o.largest.map_or("none".to_string(), |(t, d)| format!("{d:e} m/s at tick {t}"));
            launch::say!(
                "replayed robot {robot}: {} ticks, {} with a recorded command; largest difference {largest}",
                o.ticks,
                o.compared
            );
            match o.first_difference {
                Some((t, d)) => launch::say!("first difference over {} m/s: tick {t} ({d:e} m/s)", opts.tolerance),
                None => launch::say!("equal within {} m/s", opts.tolerance),
            }
            launch::say!("wrote {}", o.csv.display());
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

fn resim(a: ResimArgs) -> ExitCode {
    let opts = launch::offline::resim::ResimOptions {
        run: a.run,
        out: a.out,
        agents: a.agent,
        sets: a.set,
        domain: a.domain,
        plots: !a.no_plots,
        mcap: !a.no_mcap,
    };
    match launch::offline::resim::resim(&opts) {
        Ok(o) => {
            launch::say!("{}", launch::run_folder::tables::summary_text(&o.run.summary, &o.run.dir));
            if let Some(c) = &o.comparison {
                for r in &c.robots {
                    let over = r.first_tick_over_1mm.map_or("never".to_string(), |t| format!("from tick {t}"));
                    launch::say!(
                        "robot {}: largest deviation {:.6} m at tick {}; over 1 mm {over}",
                        r.robot,
                        r.max_deviation_m,
                        r.max_deviation_tick
                    );
                }
                let s = |t: Option<f64>| t.map_or("never".to_string(), |t| format!("{t:.2} s"));
                launch::say!(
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

fn export(run: &std::path::Path, robot: u32, out: Option<&std::path::Path>) -> ExitCode {
    match launch::offline::samples::export(run, robot, out) {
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
fn bench(args: &[std::ffi::OsString]) -> ExitCode {
    use std::os::unix::process::CommandExt;
    let path = launch::supervision::children::bin_dir().join("bench");
    let e = std::process::Command::new(&path).args(args).exec();
    eprintln!(
        "launch bench: cannot run {}: {e} (the benchmark is outside the default build: `cargo build --release -p bench`)",
        path.display()
    );
    ExitCode::FAILURE
}

/// `--remote` and its companions, as the launcher takes them (checked with the scenario later).
fn remote_options(
    robots: Vec<u32>,
    listen: Vec<String>,
    key_file: Option<PathBuf>,
    users: Option<PathBuf>,
    join_timeout: Option<f64>,
    lease: Option<f64>,
    tls: scenario::tls::TlsFiles,
) -> Option<launch::remote::RemoteOptions> {
    if robots.is_empty() {
        return None;
    }
    let join_timeout_s = join_timeout.unwrap_or(launch::remote::DEFAULT_JOIN_TIMEOUT.as_secs_f64());
    use launch::remote::AccessFile;
    // Neither: the check names --key-file (an empty path is no file).
    let access = users.map(AccessFile::Users).unwrap_or_else(|| AccessFile::Key(key_file.unwrap_or_default()));
    Some(launch::remote::RemoteOptions { robots, listen, access, join_timeout_s, lease_s: lease, tls })
}

fn montecarlo(opts: &launch::montecarlo::MonteCarloOptions) -> ExitCode {
    match launch::montecarlo::run_montecarlo(opts) {
        Ok(r) => {
            launch::say!("{}", launch::montecarlo::summary_line(&r));
            launch::say!(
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
