//! Agents on other hosts: `launch --remote 2,3 --listen tcp/ADDR:PORT --key-file FILE` (one key
//! for every host) or `--users FILE` (one line per host, each with its robots); over TLS with
//! `--listen tls/ADDR:PORT --tls-ca --tls-cert --tls-key` (and `--mtls`). The launcher
//! starts the serving `bridge` in the run's domain instead of agents 2 and 3, and waits up to
//! `--join-timeout` for those to join through it before tick 0.

use crate::error::LaunchError;
use crate::supervision::children::{Children, Role};
use ipc::Domain;
pub use scenario::credentials::AccessFile;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long the launcher waits for remote agents unless told otherwise.
pub const DEFAULT_JOIN_TIMEOUT: Duration = Duration::from_secs(30);

/// The robots whose agents run on other hosts, and how the bridge reaches them.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteOptions {
    /// Robot ids, without repeats.
    pub robots: Vec<u32>,
    /// `tcp/ADDR:PORT` or `tls/ADDR:PORT` endpoints the bridge listens on.
    pub listen: Vec<String>,
    /// Who may join.
    pub access: AccessFile,
    /// How long to wait for the remote agents before tick 0, s.
    pub join_timeout_s: f64,
    /// The Zenoh lease, s (`None`: the bridge's default).
    pub lease_s: Option<f64>,
    /// The TLS files for `tls/` endpoints, passed to the serving bridge.
    pub tls: scenario::tls::TlsFiles,
}

/// `--remote` and its companions as the command line gives them (flattened into `launch`'s flags);
/// [`RemoteArgs::options`] makes them the [`RemoteOptions`] the run checks with the scenario.
#[derive(clap::Args, Debug, Clone, Default)]
#[command(group(clap::ArgGroup::new("remote_access").args(["key_file", "users"])))]
pub struct RemoteArgs {
    /// Agents on other hosts: these robots' agents join through the Zenoh bridge, for example
    /// `--remote 2,3` (needs --listen, and --key-file or --users).
    #[arg(long, value_delimiter = ',', requires_all = ["listen", "remote_access"])]
    pub remote: Vec<u32>,
    /// With --remote: where the bridge listens for the other hosts, tcp/ADDR:PORT or tls/ADDR:PORT
    /// (repeatable).
    #[arg(long, requires = "remote")]
    pub listen: Vec<String>,
    /// With --remote: the key file every host's bridge holds (one line USER:PASSWORD, mode 600);
    /// every holder of it is trusted fully.
    #[arg(long, requires = "remote", conflicts_with = "users")]
    pub key_file: Option<PathBuf>,
    /// With --remote, instead of --key-file: who may join, one line USER:PASSWORD:ROBOTS per host
    /// (mode 600); each host's bridge holds its own USER:PASSWORD and may drive its robots only.
    #[arg(long, requires = "remote")]
    pub users: Option<PathBuf>,
    /// With --remote: seconds to wait for the remote agents before tick 0 (default 30).
    #[arg(long, requires = "remote", allow_hyphen_values = true)]
    pub join_timeout: Option<f64>,
    /// With --remote: the Zenoh link lease, s (default 3): a host silent this long is gone.
    #[arg(long, requires = "remote", allow_hyphen_values = true)]
    pub lease: Option<f64>,
    /// With --remote and --listen tls/ADDR:PORT: the certificate (PEM) of the CA that signed every
    /// host's certificate.
    #[arg(long, requires = "remote")]
    pub tls_ca: Option<PathBuf>,
    /// With --listen tls/…: the run's host's certificate (PEM), naming the address the others
    /// connect to.
    #[arg(long, requires = "remote")]
    pub tls_cert: Option<PathBuf>,
    /// With --listen tls/…: the run's host's private key (PEM), mode 600.
    #[arg(long, requires = "remote")]
    pub tls_key: Option<PathBuf>,
    /// With --listen tls/…: mutual TLS, every joining host presents a certificate the CA signed
    /// (with --users, one whose common name is its user name).
    #[arg(long, requires = "remote")]
    pub mtls: bool,
}

impl RemoteArgs {
    /// The remote agents the flags ask for, `None` without `--remote` (checked with the scenario
    /// later, [`RemoteOptions::validate`]).
    pub fn options(&self) -> Option<RemoteOptions> {
        if self.remote.is_empty() {
            return None;
        }
        let join_timeout_s = self.join_timeout.unwrap_or(DEFAULT_JOIN_TIMEOUT.as_secs_f64());
        // Neither: the check names --key-file (an empty path is no file).
        let access = match (&self.users, &self.key_file) {
            (Some(users), _) => AccessFile::Users(users.clone()),
            (None, key) => AccessFile::Key(key.clone().unwrap_or_default()),
        };
        let tls = scenario::tls::TlsFiles {
            ca: self.tls_ca.clone(),
            cert: self.tls_cert.clone(),
            key: self.tls_key.clone(),
            mtls: self.mtls,
        };
        Some(RemoteOptions {
            robots: self.remote.clone(),
            listen: self.listen.clone(),
            access,
            join_timeout_s,
            lease_s: self.lease,
            tls,
        })
    }
}

impl RemoteOptions {
    /// Checks the flags against a scenario of `robots` robots.
    pub fn validate(&self, robots: usize) -> Result<(), LaunchError> {
        let bad = |flag: &'static str, value: String, why: String| LaunchError::BadRemote { flag, value, why };
        if self.robots.is_empty() {
            return Err(bad("--remote", String::new(), "name at least one robot, for example 2,3".into()));
        }
        for (i, id) in self.robots.iter().enumerate() {
            if *id == 0 || *id as usize > robots {
                return Err(bad("--remote", id.to_string(), format!("the scenario has robots 1 to {robots}")));
            }
            if self.robots[..i].contains(id) {
                return Err(bad("--remote", id.to_string(), "named twice".into()));
            }
        }
        if self.listen.is_empty() {
            return Err(bad("--listen", String::new(), "--remote needs --listen tcp/ADDR:PORT".into()));
        }
        for l in &self.listen {
            if !(l.starts_with("tcp/") || l.starts_with("tls/")) {
                let why = "only TCP and TLS endpoints are used: tcp/ADDR:PORT or tls/ADDR:PORT";
                return Err(bad("--listen", l.clone(), why.into()));
            }
        }
        // As the bridge checks them (exit 2 there and here).
        let refused = |e: scenario::credentials::CredentialsError| LaunchError::BadRemote {
            flag: e.flag,
            value: e.path,
            why: e.why,
        };
        self.tls.load(scenario::tls::TlsSide::Listen, "--listen", &self.listen).map_err(refused)?;
        match &self.access {
            AccessFile::Key(path) => {
                scenario::credentials::read_key_file(path).map_err(refused)?;
            }
            AccessFile::Users(path) => {
                scenario::credentials::read_users_file(path)
                    .map_err(refused)?
                    .check_serves("--remote", &self.robots)
                    .map_err(refused)?;
            }
        }
        let t = self.join_timeout_s;
        if !(t > 0.0 && t <= 3600.0) {
            return Err(bad("--join-timeout", t.to_string(), "must be 0 to 3600 s".into()));
        }
        if let Some(l) = self.lease_s
            && !(l.is_finite() && (0.2..=60.0).contains(&l))
        {
            return Err(bad("--lease", l.to_string(), "the lease must be 0.2 to 60 s".into()));
        }
        Ok(())
    }

    /// The join timeout (valid once [`RemoteOptions::validate`] passed).
    pub fn join_timeout(&self) -> Duration {
        Duration::from_secs_f64(if self.join_timeout_s > 0.0 { self.join_timeout_s.min(3600.0) } else { 0.0 })
    }

    pub fn is_remote(&self, id: u32) -> bool {
        self.robots.contains(&id)
    }

    /// Starts the serving bridge in `domain`.
    /// Starts the serving bridge; `restart` is the run's policy, which it sends to the joining
    /// bridges for the agents they start.
    pub fn spawn_bridge(
        &self,
        kids: &mut Children,
        bins: &Path,
        domain: &Domain,
        restart: &crate::supervision::policy::Restart,
    ) -> Result<u32, LaunchError> {
        let serve = self.robots.iter().map(u32::to_string).collect::<Vec<_>>().join(",");
        let mut args: Vec<String> = vec!["--serve".into(), serve];
        args.extend([self.access.flag().into(), self.access.path().display().to_string()]);
        for l in &self.listen {
            args.extend(["--listen".into(), l.clone()]);
        }
        if let Some(l) = self.lease_s {
            args.extend(["--lease".into(), l.to_string()]);
        }
        args.extend(self.tls.args());
        args.extend(["--domain".into(), domain.to_string()]);
        args.extend(["--restart".into(), restart.policy.as_str().into()]);
        args.extend(["--max-restarts".into(), restart.max_restarts.to_string()]);
        args.extend(["--restart-backoff".into(), restart.backoff.as_secs_f64().to_string()]);
        kids.spawn_program(Role::Bridge, &bins.join("bridge"), &args)
            .map_err(|source| LaunchError::Spawn { role: Role::Bridge, source })
    }
}

/// Splits the not-yet-connected agents into local ones and remote ones, and says which limit has
/// passed: `Some(error)` once local agents missed `ready_timeout` or remote ones `join_timeout`.
pub(crate) fn overdue(
    missing: Vec<String>,
    missing_remote: Vec<u32>,
    elapsed: Duration,
    ready_timeout: Duration,
    join_timeout: Duration,
) -> Option<LaunchError> {
    if !missing.is_empty() && elapsed > ready_timeout {
        return Some(LaunchError::NotReady { waited: ready_timeout, missing: missing.join(", ") });
    }
    if !missing_remote.is_empty() && elapsed > join_timeout {
        let ids = missing_remote.iter().map(|id| format!("agent {id}")).collect::<Vec<_>>().join(", ");
        return Some(LaunchError::RemoteNotJoined { missing: ids, waited: join_timeout });
    }
    None
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn opts(robots: Vec<u32>, listen: &str, key: &Path) -> RemoteOptions {
        RemoteOptions {
            robots,
            listen: vec![listen.into()],
            access: AccessFile::Key(key.into()),
            join_timeout_s: DEFAULT_JOIN_TIMEOUT.as_secs_f64(),
            lease_s: None,
            tls: Default::default(),
        }
    }

    #[test]
    fn remote_flags_are_checked_against_the_scenario() {
        use std::os::unix::fs::PermissionsExt;
        let secret = |text: &str, mode: u32| {
            let f = tempfile::NamedTempFile::new().unwrap();
            std::fs::write(f.path(), text).unwrap();
            std::fs::set_permissions(f.path(), std::fs::Permissions::from_mode(mode)).unwrap();
            f
        };
        let key = secret("formation:0123456789abcdef\n", 0o600);
        let open = secret("formation:0123456789abcdef\n", 0o644);
        let short = secret("formation:short\n", 0o600);
        assert!(opts(vec![2, 3], "tcp/127.0.0.1:7447", key.path()).validate(3).is_ok());
        let users = secret("hostb:0123456789abcdef-b:2\nhostc:0123456789abcdef-c:3\n", 0o600);
        let with_users = |robots: Vec<u32>| RemoteOptions {
            access: AccessFile::Users(users.path().into()),
            ..opts(robots, "tcp/127.0.0.1:7447", key.path())
        };
        assert!(with_users(vec![2, 3]).validate(3).is_ok());
        let e = with_users(vec![2]).validate(3).unwrap_err();
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("--users") && e.to_string().contains("user `hostc` may drive robot 3"), "{e}");
        let e = with_users(vec![2, 3, 1]).validate(3).unwrap_err().to_string();
        assert!(e.contains("no user may drive robot 1"), "{e}");
        for (o, says) in [
            (opts(vec![4], "tcp/127.0.0.1:7447", key.path()), "robots 1 to 3"),
            (opts(vec![2, 2], "tcp/127.0.0.1:7447", key.path()), "named twice"),
            (opts(vec![2], "udp/127.0.0.1:7447", key.path()), "--listen"),
            (
                opts(vec![2], "tls/127.0.0.1:7447", key.path()),
                "`--listen tls/127.0.0.1:7447`: a TLS endpoint needs --tls-ca",
            ),
            (opts(vec![2], "tcp/127.0.0.1:7447", Path::new("/nonexistent/key")), "--key-file"),
            (opts(vec![2], "tcp/127.0.0.1:7447", open.path()), "chmod 600"),
            (opts(vec![2], "tcp/127.0.0.1:7447", short.path()), "at least 16 characters"),
        ] {
            let e = o.validate(3).unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
    }

    #[test]
    fn remote_agents_need_socket_events_and_say_so() {
        use std::os::unix::fs::PermissionsExt;
        let key = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(key.path(), "formation:0123456789abcdef\n").unwrap();
        std::fs::set_permissions(key.path(), std::fs::Permissions::from_mode(0o600)).unwrap();
        let run = |events| {
            let remote = RemoteArgs {
                remote: vec![2],
                listen: vec!["tcp/127.0.0.1:7447".into()],
                key_file: Some(key.path().into()),
                ..Default::default()
            };
            assert_eq!(remote.options(), Some(opts(vec![2], "tcp/127.0.0.1:7447", key.path())));
            let o = crate::run::options::RunOptions { remote, events, ..Default::default() };
            crate::run::plan::Plan::new(&o).map(|p| p.events)
        };
        assert_eq!(run(None).unwrap(), ipc::EventKind::Socket);
        let e = run(Some(ipc::EventKind::Futex)).unwrap_err();
        assert!(e.is_bad_input());
        assert_eq!(
            e.to_string(),
            "`--remote 2`: remote agents join through the bridge, which waits on several channels at once (an \
             iceoryx2 WaitSet), and only socket events can be waited on so: run with --events socket"
        );
    }

    #[test]
    fn missing_remote_agents_are_named_only_after_the_join_timeout() {
        let (ready, join) = (Duration::from_secs(10), Duration::from_secs(30));
        assert!(overdue(vec![], vec![2], Duration::from_secs(20), ready, join).is_none());
        let e = overdue(vec![], vec![2, 3], Duration::from_secs(31), ready, join).unwrap().to_string();
        assert!(e.contains("agent 2, agent 3") && e.contains("30s"), "{e}");
        let e = overdue(vec!["plant".into()], vec![], Duration::from_secs(11), ready, join).unwrap().to_string();
        assert!(e.contains("plant"), "{e}");
    }
}
