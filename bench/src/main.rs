//! `bench` (also `launch bench`): the benchmark's command line; the work is in the library.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Measures the cycle (iceoryx2 against Unix-socket baseline and floor), its hops, a payload
/// sweep and a realtime run; prints a table, writes bench.json and bench.svg.
#[derive(Parser, Debug)]
#[command(name = "launch bench", version)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Small counts, under 30 s (checks that everything runs; figures are rough).
    #[arg(long)]
    quick: bool,
    /// Folder for bench.json, bench.svg and the realtime run.
    #[arg(long, default_value = "bench")]
    out: PathBuf,
    /// Seconds of the realtime run (default 60, or 3 with --quick).
    #[arg(long, allow_hyphen_values = true)]
    realtime: Option<f64>,
    /// Scenario whose formation is cycled (default: the paper's).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Also measure the cycle for these formation sizes (robots on a circle), for example
    /// `--robots 3,6,10,16`.
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u16).range(2..=16))]
    robots: Vec<u16>,
    /// Instead: what the Zenoh bridge costs (agents 2 and 3 behind it over loopback TCP, beside
    /// the local cycle; then a realtime run with them); writes bench-remote.json.
    #[arg(long, conflicts_with_all = ["scenario", "robots"])]
    remote: bool,
    /// With --remote: also over loopback TLS, with DIR/ca.pem and, naming 127.0.0.1, the serving
    /// bridge's DIR/host.pem and DIR/host.key (mode 600; docs/remote-agents.md makes them).
    #[arg(long, value_name = "DIR", requires = "remote")]
    tls: Option<PathBuf>,
    /// A second realtime run with robot 2 driven by PROGRAM (`--agent` of the launcher), beside
    /// our agents; default: the Python paper agent if `target/py-venv` exists (`python/setup-venv.sh`).
    #[arg(long, value_name = "ID=PROGRAM")]
    other_agent: Option<String>,
    /// Instead: the ROS 2 hop at 20 Hz (robot 2 driven by examples/ros2/paper_node.py through
    /// ros2-bridge, beside our agents 1 and 3); writes bench-ros2.json. Run from the repository root.
    #[arg(long, conflicts_with_all = ["scenario", "robots", "remote", "other_agent", "no_other_agent"])]
    ros2: bool,
    /// With --ros2: the Python of the ROS venv (python/setup-ros-venv.sh makes it).
    /// [default: target/ros-venv/bin/python]
    #[arg(long, value_name = "PY", requires = "ros2")]
    ros_python: Option<PathBuf>,
    /// No second realtime run.
    #[arg(long, conflicts_with = "other_agent")]
    no_other_agent: bool,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// A process of the benchmark (started by the benchmark itself).
    #[command(hide = true)]
    Peer {
        /// `receiver` (the payload sweep), `plant` or `agent:N` (the cycle on a socket transport).
        #[arg(long, default_value = "receiver")]
        role: String,
        #[arg(long)]
        transport: bench::sockets::Transport,
        #[arg(long)]
        domain: ipc::Domain,
        #[arg(long, default_value_t = 0)]
        count: usize,
    },
}

fn main() -> ExitCode {
    // SAFETY: setting a signal's disposition before any thread is started.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_IGN) };
    let cli = Cli::parse();
    ipc::cli::quiet_iceoryx2();
    match cli.command {
        Some(Command::Peer { role, transport, domain, count }) => peer(&role, transport, &domain, count),
        None if cli.remote => {
            let opts = bench::remote::RemoteBenchOptions {
                quick: cli.quick,
                out: cli.out,
                realtime_s: cli.realtime,
                tls: cli.tls,
            };
            remote(&opts)
        }
        None if cli.ros2 => ros2(&bench::ros2::Ros2BenchOptions {
            out: cli.out,
            realtime_s: cli.realtime,
            quick: cli.quick,
            python: cli.ros_python.unwrap_or_else(|| PathBuf::from("target/ros-venv/bin/python")),
            node: PathBuf::from("examples/ros2/paper_node.py"),
        }),
        None => local(&bench::BenchOptions {
            quick: cli.quick,
            out: cli.out,
            realtime_s: cli.realtime,
            scenario: cli.scenario,
            robots: cli.robots.into_iter().map(usize::from).collect(),
            other_agent: if cli.no_other_agent { None } else { cli.other_agent.or_else(bench::default_other_agent) },
        }),
    }
}

fn local(opts: &bench::BenchOptions) -> ExitCode {
    match bench::run_bench(opts) {
        Ok(report) => {
            launch::say!("{}", bench::table(&report).trim_end());
            launch::say!(
                "wrote {} and {}",
                opts.out.join("bench.json").display(),
                opts.out.join("bench.svg").display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("launch bench: {e}");
            ExitCode::from(if e.is_bad_input() { 2 } else { 1 })
        }
    }
}

fn remote(opts: &bench::remote::RemoteBenchOptions) -> ExitCode {
    match bench::remote::run(opts) {
        Ok(report) => {
            launch::say!("{}", bench::remote::table(&report).trim_end());
            launch::say!("wrote {}", opts.out.join("bench-remote.json").display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("launch bench --remote: {e}");
            ExitCode::FAILURE
        }
    }
}

fn ros2(opts: &bench::ros2::Ros2BenchOptions) -> ExitCode {
    if let Err(e) = bench::ros2::check(opts) {
        eprintln!("launch bench --ros2: {e}");
        return ExitCode::from(2);
    }
    match bench::ros2::run(opts) {
        Ok(report) => {
            launch::say!("{}", bench::ros2::table(&report).trim_end());
            launch::say!("wrote {}", opts.out.join("bench-ros2.json").display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("launch bench --ros2: {e}");
            ExitCode::FAILURE
        }
    }
}

fn peer(role: &str, transport: bench::sockets::Transport, domain: &ipc::Domain, count: usize) -> ExitCode {
    use bench::peers::{PeerRole, run_peer};
    let result = match role {
        "receiver" => bench::payload::peer(transport, domain, count).map_err(|e| e.to_string()),
        "plant" => run_peer(PeerRole::Plant, domain, transport),
        r => match r.strip_prefix("agent:").map(str::parse::<u32>) {
            Some(Ok(id)) => run_peer(PeerRole::Agent(id), domain, transport),
            _ => Err(format!("`--role {r}`: use receiver, plant or agent:N")),
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench peer: {e}");
            ExitCode::FAILURE
        }
    }
}
