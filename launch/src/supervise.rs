//! The launcher's supervision of a running system: reaping exited children, restarting agents by
//! the restart policy after the back-off, `--kill` fault injection, and the events they leave in
//! the recording.

use crate::children::{self, Children, Role};
use crate::record::Event;
use crate::run::{Kill, LaunchError, RunOptions};
use shared::ids::Domain;
use shared::ipc;
use shared::scenario::{RestartPolicy, Scenario};
use std::path::Path;
use std::time::{Duration, Instant};

/// Restarts agents by the scenario's policy, injects `--kill`s, and collects what it did.
pub(crate) struct Supervisor<'a> {
    policy: RestartPolicy,
    max_restarts: u32,
    backoff: Duration,
    bins: &'a Path,
    domain: &'a Domain,
    restarts: Vec<u32>,
    due: Vec<Option<Instant>>,
    kills: Vec<Kill>,
    /// Events since the last recorded frame.
    pub(crate) events: Vec<Event>,
}

impl<'a> Supervisor<'a> {
    pub(crate) fn new(scenario: &Scenario, opts: &'a RunOptions, bins: &'a Path) -> Self {
        let n = scenario.robots.len();
        Self {
            policy: scenario.restart,
            max_restarts: scenario.max_restarts,
            backoff: Duration::from_secs_f64(scenario.restart_backoff_s),
            bins,
            domain: &opts.domain,
            restarts: vec![0; n],
            due: vec![None; n],
            kills: opts.kills.clone(),
            events: Vec::new(),
        }
    }

    fn log(&mut self, tick: u64, event: Event) {
        eprintln!("launch: tick {tick}: {event}");
        self.events.push(event);
    }

    /// Reaps exited children: a dead plant ends the run; a dead agent is restarted (after the
    /// back-off) if the policy says so.
    pub(crate) fn reap(&mut self, kids: &mut Children, tick: u64, recorded: usize) -> Result<(), LaunchError> {
        let exited = kids.reap();
        if exited.is_empty() {
            return Ok(());
        }
        for (role, status) in exited {
            let Role::Agent(robot) = role else {
                return Err(LaunchError::PlantExited { tick, status: children::describe(status), recorded });
            };
            let clean = status.success();
            self.log(tick, Event::AgentExited { robot, status: children::describe(status), clean });
            let i = robot as usize - 1;
            if self.policy.restarts(clean) {
                if self.restarts[i] < self.max_restarts {
                    self.due[i] = Some(Instant::now() + self.backoff);
                } else {
                    self.log(tick, Event::RestartsExhausted { robot, restarts: self.restarts[i] });
                }
            }
        }
        // Free the dead agents' ports now, so that the plant sees them gone.
        let _ = ipc::remove_dead_nodes(self.domain);
        Ok(())
    }

    /// At the start of tick `tick`: restarts that are due, then the kills of this tick.
    pub(crate) fn on_tick(&mut self, kids: &mut Children, tick: u64) -> Result<(), LaunchError> {
        let now = Instant::now();
        for i in 0..self.due.len() {
            if self.due[i].is_some_and(|t| t <= now) {
                self.due[i] = None;
                let role = Role::Agent(i as u32 + 1);
                let pid =
                    kids.spawn(role, self.bins, self.domain).map_err(|source| LaunchError::Spawn { role, source })?;
                self.restarts[i] += 1;
                self.log(tick, Event::AgentRestarted { robot: i as u32 + 1, attempt: self.restarts[i], pid });
            }
        }
        let kills: Vec<Kill> = self.kills.iter().filter(|k| k.tick == tick).copied().collect();
        for k in kills {
            if let Some(pid) = kids.signal(Role::Agent(k.robot), libc::SIGKILL) {
                self.log(tick, Event::AgentKilled { robot: k.robot, pid });
            } else {
                eprintln!("launch: tick {tick}: --kill {}@{tick}: agent {} is not running", k.robot, k.robot);
            }
        }
        Ok(())
    }
}
