//! Agents on other hosts: `launch --remote 2,3 --listen tcp/ADDR:PORT --key-file FILE`. The
//! launcher starts the serving `bridge` in the run's domain instead of agents 2 and 3, and waits
//! up to `--join-timeout` for those to join through it before tick 0.

use crate::error::LaunchError;
use crate::supervision::children::{Children, Role};
use ipc::Domain;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long the launcher waits for remote agents unless told otherwise.
pub const DEFAULT_JOIN_TIMEOUT: Duration = Duration::from_secs(30);

/// The robots whose agents run on other hosts, and how the bridge reaches them.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteOptions {
    /// Robot ids, without repeats.
    pub robots: Vec<u32>,
    /// `tcp/ADDR:PORT` endpoints the bridge listens on.
    pub listen: Vec<String>,
    pub key_file: PathBuf,
    /// How long to wait for the remote agents before tick 0, s.
    pub join_timeout_s: f64,
    /// The Zenoh lease, s (`None`: the bridge's default).
    pub lease_s: Option<f64>,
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
            if !l.starts_with("tcp/") {
                return Err(bad("--listen", l.clone(), "only TCP endpoints are used: tcp/ADDR:PORT".into()));
            }
        }
        if !self.key_file.is_file() {
            return Err(bad("--key-file", self.key_file.display().to_string(), "no such file".into()));
        }
        {
            use std::os::unix::fs::PermissionsExt;
            // As the bridge checks it (exit 2 there and here): a secret is its owner's only.
            let mode = std::fs::metadata(&self.key_file).map(|m| m.permissions().mode() & 0o777).unwrap_or(0);
            if mode & 0o077 != 0 {
                return Err(bad(
                    "--key-file",
                    self.key_file.display().to_string(),
                    format!("its mode is {mode:03o}; it holds a secret, so allow its owner only (chmod 600)"),
                ));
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
        let mut args: Vec<String> = vec!["--serve".into(), serve, "--key-file".into()];
        args.push(self.key_file.display().to_string());
        for l in &self.listen {
            args.extend(["--listen".into(), l.clone()]);
        }
        if let Some(l) = self.lease_s {
            args.extend(["--lease".into(), l.to_string()]);
        }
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
            key_file: key.into(),
            join_timeout_s: DEFAULT_JOIN_TIMEOUT.as_secs_f64(),
            lease_s: None,
        }
    }

    #[test]
    fn remote_flags_are_checked_against_the_scenario() {
        use std::os::unix::fs::PermissionsExt;
        let key = tempfile::NamedTempFile::new().unwrap();
        std::fs::set_permissions(key.path(), std::fs::Permissions::from_mode(0o600)).unwrap();
        let open = tempfile::NamedTempFile::new().unwrap();
        std::fs::set_permissions(open.path(), std::fs::Permissions::from_mode(0o644)).unwrap();
        assert!(opts(vec![2, 3], "tcp/127.0.0.1:7447", key.path()).validate(3).is_ok());
        for (o, says) in [
            (opts(vec![4], "tcp/127.0.0.1:7447", key.path()), "robots 1 to 3"),
            (opts(vec![2, 2], "tcp/127.0.0.1:7447", key.path()), "named twice"),
            (opts(vec![2], "udp/127.0.0.1:7447", key.path()), "--listen"),
            (opts(vec![2], "tcp/127.0.0.1:7447", Path::new("/nonexistent/key")), "--key-file"),
            (opts(vec![2], "tcp/127.0.0.1:7447", open.path()), "chmod 600"),
        ] {
            let e = o.validate(3).unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
    }

    #[test]
    fn remote_agents_need_socket_events_and_say_so() {
        let key = tempfile::NamedTempFile::new().unwrap();
        let run = |events| {
            let o = crate::RunOptions {
                remote: Some(opts(vec![2], "tcp/127.0.0.1:7447", key.path())),
                events,
                ..Default::default()
            };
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
