//! `bridge`: carries a run between hosts over Zenoh. On an agents' host:
//! `bridge --domain NAME --connect tcp/ADDR:PORT --key-file FILE`; on the run's host the launcher
//! starts `bridge --domain RUN --listen tcp/ADDR:PORT --key-file FILE --serve 2,3` itself. Over
//! TLS: `tls/ADDR:PORT` endpoints with `--tls-ca`, `--tls-cert`, `--tls-key` (and `--mtls`).
//!
//! Exit codes: 0 the run ended (or SIGINT/SIGTERM); 1 a failure (key refused, no run host, the
//! run's host lost); 2 bad input.

use bridge::BridgeError;
use bridge::join::{JoinEnd, JoinOptions};
use bridge::serve::ServeOptions;
use clap::Parser;
use scenario::credentials::AccessFile;
use std::path::PathBuf;
use std::process::ExitCode;

/// Carries a formation run between hosts over Zenoh (TCP or TLS, user/password authentication).
#[derive(Parser, Debug)]
#[command(name = "bridge", version, about)]
#[command(group(clap::ArgGroup::new("side").required(true).args(["listen", "connect"])))]
struct Args {
    /// This host's iceoryx2 domain: the run's (with --listen) or the agents' (with --connect).
    #[arg(long, default_value = ipc::DEFAULT_DOMAIN)]
    domain: String,
    /// The run's host: listen for joining bridges here (tcp/ADDR:PORT or tls/ADDR:PORT; repeatable).
    #[arg(long, requires = "serve")]
    listen: Vec<String>,
    /// An agents' host: connect to the run's host there (tcp/ADDR:PORT or tls/ADDR:PORT; repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// This host's key: one line USER:PASSWORD (at least 16 characters), mode 600. With a shared
    /// key, the same on every host; with --users on the run's host, this host's line of it.
    #[arg(long, required_unless_present = "users", conflicts_with = "users")]
    key_file: Option<PathBuf>,
    /// With --listen: who may join, one line USER:PASSWORD:ROBOTS per host (mode 600), instead of
    /// one shared --key-file: each host may drive its robots only.
    #[arg(long, requires = "listen")]
    users: Option<PathBuf>,
    /// With --listen: the robots whose agents run on other hosts, for example 2,3.
    #[arg(long, value_delimiter = ',')]
    serve: Vec<u32>,
    /// Zenoh link lease, s: a host silent this long is taken for gone.
    #[arg(long, default_value_t = bridge::net::DEFAULT_LEASE.as_secs_f64())]
    lease: f64,
    /// This host's name in liveliness keys and refusals (default: the system's host name).
    #[arg(long)]
    host: Option<String>,
    /// With --connect: seconds to wait for the run's host to answer.
    #[arg(long, default_value_t = 30.0)]
    join_timeout: f64,
    /// With --connect: seconds the agents are kept when the run's host goes silent, before the
    /// bridge ends them and exits.
    #[arg(long, default_value_t = 30.0)]
    rejoin: f64,
    /// With --connect: start this host's agent for robot ID (`--agent 2`, ours) or a program of
    /// the user's (`--agent '3=python3 my_agent.py'`), supervised with the run's restart policy
    /// (repeatable).
    #[arg(long, value_name = "ID[=PROGRAM]", conflicts_with = "listen")]
    agent: Vec<bridge::agents::AgentSpec>,
    /// With --listen: the run's restart policy, sent to the joining bridges (set by the launcher).
    #[arg(long, default_value = "on-failure", value_parser = clap::value_parser!(scenario::RestartPolicy))]
    restart: scenario::RestartPolicy,
    /// With --listen: the run's restarts per robot (set by the launcher).
    #[arg(long, default_value_t = 10)]
    max_restarts: u32,
    /// With --listen: the run's restart back-off, s (set by the launcher).
    #[arg(long, default_value_t = 0.1)]
    restart_backoff: f64,
    /// With tls/ endpoints: the certificate (PEM) of the CA that signed every host's certificate.
    #[arg(long)]
    tls_ca: Option<PathBuf>,
    /// With tls/ endpoints: this host's certificate (PEM), signed by the CA; the run's host's must
    /// name the address the others connect to. With --mtls and --users: its common name is this
    /// host's user name.
    #[arg(long)]
    tls_cert: Option<PathBuf>,
    /// With tls/ endpoints: this host's private key (PEM), mode 600.
    #[arg(long)]
    tls_key: Option<PathBuf>,
    /// With --listen tls/…: mutual TLS, every joining host presents a certificate the CA signed.
    #[arg(long, requires = "listen")]
    mtls: bool,
}

fn seconds(flag: &'static str, value: f64) -> Result<std::time::Duration, BridgeError> {
    if value.is_finite() && value > 0.0 && value <= 3600.0 {
        Ok(std::time::Duration::from_secs_f64(value))
    } else {
        Err(BridgeError::Endpoint { flag, value: value.to_string(), why: "must be 0 to 3600 s".into() })
    }
}

fn run(a: Args) -> Result<String, BridgeError> {
    let lease = bridge::net::check_lease(a.lease)?;
    let host = a.host.unwrap_or_else(bridge::net::default_host);
    let domain = ipc::Domain::new(&a.domain)?;
    let tls = scenario::tls::TlsFiles { ca: a.tls_ca, cert: a.tls_cert, key: a.tls_key, mtls: a.mtls };
    if !a.listen.is_empty() {
        let backoff =
            scenario::seconds::seconds("--restart-backoff", a.restart_backoff).map_err(|e| BridgeError::Endpoint {
                flag: "--restart-backoff",
                value: a.restart_backoff.to_string(),
                why: e.to_string(),
            })?;
        let restart = bridge::agents::Restart { policy: a.restart, max_restarts: a.max_restarts, backoff };
        let access = match (a.users, a.key_file) {
            (Some(users), _) => AccessFile::Users(users),
            (None, key) => AccessFile::Key(key.unwrap_or_default()),
        };
        let opts = ServeOptions { domain, listen: a.listen, access, serve: a.serve, lease, host, restart, tls };
        let why = bridge::serve::run(&opts)?;
        return Ok(format!("the run ended ({why})"));
    }
    let opts = JoinOptions {
        domain,
        connect: a.connect,
        key_file: a.key_file.unwrap_or_default(),
        lease,
        host,
        join_timeout: seconds("--join-timeout", a.join_timeout)?,
        rejoin: seconds("--rejoin", a.rejoin)?,
        agents: a.agent,
        tls,
    };
    match bridge::join::run(&opts)? {
        JoinEnd::Ended(why) => Ok(format!("the run ended ({why})")),
        JoinEnd::Terminated => Ok("stopped".into()),
        JoinEnd::Lost(d) => Err(BridgeError::Zenoh {
            what: "the run's host".into(),
            detail: format!("silent for {d:?} (--rejoin); the agents here were stopped"),
        }),
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    // Zenoh's links would linger 10 s on close, blocking its threads (bridge::linger).
    if !bridge::linger::in_place() {
        eprintln!("bridge: warning: TCP links linger on close (SO_LINGER): a silent peer can stall the links");
    }
    ipc::catch_termination_and_hangup();
    ipc::cli::quiet_iceoryx2();
    match run(args) {
        Ok(msg) => {
            eprintln!("bridge: {msg}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("bridge: error: {e}");
            if e.is_usage() { ExitCode::from(2) } else { ExitCode::FAILURE }
        }
    }
}
