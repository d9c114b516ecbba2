//! The agents a joining bridge starts on its host (`bridge --connect … --agent 2 --agent
//! 3=PROGRAM`): our `agent` (from the bridge's own folder, or `$FORMATION_BIN_DIR`) or a program
//! of the user's, each with `--id N --domain D` in the bridge's domain, supervised with the run's
//! restart policy (which the run's host sends with the run's description). One command per host
//! then brings its robots up; after a bridge restart its agents come back with it. An agent
//! watches the bridge as its launcher and leaves when it is gone, so none outlives it.

use scenario::RestartPolicy;
use std::path::PathBuf;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// `--agent ID` (ours) or `--agent ID=PROGRAM` (split like shell words).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AgentSpec {
    pub robot: u32,
    /// `None`: our agent.
    pub argv: Option<Vec<String>>,
}

impl std::str::FromStr for AgentSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = |why: &str| format!("`{s}` is not ID or ID=PROGRAM (for example 2, or '3=python3 my_agent.py'){why}");
        let (id, program) = match s.split_once('=') {
            Some((id, p)) => (id, Some(p)),
            None => (s, None),
        };
        let robot: u32 = id.trim().parse().map_err(|_| err(": the id is not a number"))?;
        if robot == 0 {
            return Err(err(": robot ids start at 1"));
        }
        let argv = match program {
            None => None,
            Some(p) => {
                let argv = shlex::split(p).ok_or_else(|| err(": unbalanced quotes in PROGRAM"))?;
                if let Some(why) = scenario::agent_program_problem(&argv) {
                    return Err(err(&format!(": {why}")));
                }
                Some(argv)
            }
        };
        Ok(Self { robot, argv })
    }
}

/// The run's restart policy, as the run's host sends it (in the run's description, bincode).
#[derive(Debug, Clone, Copy, PartialEq, bincode::Encode, bincode::Decode)]
pub struct Restart {
    pub policy: RestartPolicy,
    pub max_restarts: u32,
    pub backoff: Duration,
}

/// One agent of this host and what became of it.
struct Slot {
    spec: AgentSpec,
    child: Option<Child>,
    restarts: u32,
    restart_at: Option<Instant>,
}

/// The agents this bridge started, by robot.
pub struct LocalAgents {
    slots: Vec<Slot>,
    domain: String,
    bin_dir: PathBuf,
    restart: Restart,
}

impl LocalAgents {
    /// Starts every agent of `specs` in `domain`; an agent that cannot be started is said on
    /// stderr and retried by the restart policy.
    pub fn start(specs: &[AgentSpec], domain: &str, restart: Restart) -> Self {
        let slots =
            specs.iter().map(|s| Slot { spec: s.clone(), child: None, restarts: 0, restart_at: None }).collect();
        let mut agents = Self { slots, domain: domain.to_string(), bin_dir: ipc::cli::bin_dir(), restart };
        for i in 0..agents.slots.len() {
            agents.spawn(i);
        }
        agents
    }

    fn spawn(&mut self, i: usize) {
        let slot = &mut self.slots[i];
        let id = slot.spec.robot.to_string();
        let (program, args) =
            ipc::cli::agent_command(slot.spec.argv.as_deref(), &self.bin_dir, slot.spec.robot, &self.domain);
        let mut cmd = Command::new(program);
        cmd.args(args);
        match cmd.spawn() {
            Ok(child) => {
                eprintln!("bridge: started agent {id} (pid {})", child.id());
                slot.child = Some(child);
            }
            Err(e) => {
                eprintln!("bridge: cannot start agent {id}: {e}");
                slot.restart_at = Some(Instant::now() + self.restart.backoff);
            }
        }
    }

    /// Reaps agents that exited and restarts them when the policy says so and the back-off has
    /// passed. Call it every few tens of ms.
    pub fn supervise(&mut self) {
        let restart = self.restart;
        for i in 0..self.slots.len() {
            let slot = &mut self.slots[i];
            if let Some(child) = &mut slot.child
                && let Ok(Some(status)) = child.try_wait()
            {
                slot.child = None;
                let id = slot.spec.robot;
                let again = restart.policy.restarts(status.success()) && slot.restarts < restart.max_restarts;
                eprintln!(
                    "bridge: agent {id} exited ({status}); {}",
                    if again { "restarting it" } else { "not restarting it (the run's restart policy)" }
                );
                if again {
                    slot.restart_at = Some(Instant::now() + restart.backoff);
                }
            }
            if slot.child.is_none() && slot.restart_at.is_some_and(|t| Instant::now() >= t) {
                slot.restart_at = None;
                slot.restarts += 1;
                self.spawn(i);
            }
        }
    }

    /// Restarts so far, by robot id.
    pub fn restarts(&self) -> Vec<(u32, u32)> {
        self.slots.iter().map(|s| (s.spec.robot, s.restarts)).collect()
    }

    /// Ends the agents still running: they have `grace` to leave by themselves (the run's stop
    /// reaches them as a sample), then SIGKILL; every one is reaped.
    pub fn stop(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        for slot in &mut self.slots {
            slot.restart_at = None;
            let Some(mut child) = slot.child.take() else {
                continue;
            };
            while Instant::now() < deadline && matches!(child.try_wait(), Ok(None)) {
                std::thread::sleep(Duration::from_millis(20));
            }
            if matches!(child.try_wait(), Ok(None)) {
                let _ = child.kill();
            }
            let _ = child.wait();
        }
    }
}

impl Drop for LocalAgents {
    fn drop(&mut self) {
        self.stop(Duration::ZERO);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_are_ours_or_a_program() {
        assert_eq!("2".parse::<AgentSpec>(), Ok(AgentSpec { robot: 2, argv: None }));
        assert_eq!(
            "3=python3 'my agent.py'".parse::<AgentSpec>(),
            Ok(AgentSpec { robot: 3, argv: Some(vec!["python3".into(), "my agent.py".into()]) })
        );
        for bad in ["x", "0", "2=", "2='open"] {
            assert!(bad.parse::<AgentSpec>().is_err(), "{bad}");
        }
    }
}
