//! The launcher's supervision of a running system: reaping exited children, restarting agents by
//! the restart policy after the back-off, `--kill` fault injection, and the events they leave in
//! the recording.

use crate::children::{self, Children, Role};
use crate::driver::Supervise;
use crate::error::LaunchError;
use crate::plan::{Kill, Plan, Restart};
use crate::record::Event;
use shared::ids::{Domain, RobotId};
use shared::ipc;
use std::path::Path;
use std::time::Instant;

/// Restarts agents by the scenario's policy, injects `--kill`s, and collects what it did.
pub(crate) struct Supervisor<'a> {
    kids: &'a mut Children,
    restart: Restart,
    bins: &'a Path,
    domain: &'a Domain,
    /// Restarts so far, robot i at index i − 1.
    restarts: Vec<u32>,
    /// When each robot's agent is due to be started again.
    due: Vec<Option<Instant>>,
    kills: &'a [Kill],
    /// Events since the last recorded frame.
    events: Vec<Event>,
}

impl<'a> Supervisor<'a> {
    pub(crate) fn new(plan: &'a Plan, kids: &'a mut Children, bins: &'a Path) -> Self {
        let n = plan.scenario.robots.len();
        Self {
            kids,
            restart: plan.restart,
            bins,
            domain: &plan.domain,
            restarts: vec![0; n],
            due: vec![None; n],
            kills: &plan.kills,
            events: Vec::new(),
        }
    }

    fn log(&mut self, tick: u64, event: Event) {
        eprintln!("launch: tick {tick}: {event}");
        self.events.push(event);
    }

    /// Agent `robot` exited with `status`: restart it after the back-off if the policy says so.
    fn agent_exited(&mut self, tick: u64, robot: RobotId, status: std::process::ExitStatus) {
        let clean = status.success();
        self.log(tick, Event::AgentExited { robot: robot.get(), status: children::describe(status), clean });
        if !self.restart.policy.restarts(clean) {
            return;
        }
        let i = robot.index();
        if self.restarts[i] < self.restart.max_restarts {
            self.due[i] = Some(Instant::now() + self.restart.backoff);
        } else {
            self.log(tick, Event::RestartsExhausted { robot: robot.get(), restarts: self.restarts[i] });
        }
    }

    /// Starts the agents whose back-off is over.
    fn restart_due(&mut self, tick: u64) -> Result<(), LaunchError> {
        let now = Instant::now();
        for i in 0..self.due.len() {
            if self.due[i].is_some_and(|t| t <= now) {
                self.due[i] = None;
                let robot = RobotId::from_index(i);
                let role = Role::Agent(robot.get());
                let pid =
                    self.kids.spawn(role, self.bins, self.domain).map_err(|source| LaunchError::Spawn { role, source })?;
                self.restarts[i] += 1;
                self.log(tick, Event::AgentRestarted { robot: robot.get(), attempt: self.restarts[i], pid });
            }
        }
        Ok(())
    }

    /// Sends SIGKILL to the agents `--kill` names for this tick.
    fn inject_kills(&mut self, tick: u64) {
        let kills: Vec<Kill> = self.kills.iter().filter(|k| k.tick == tick).copied().collect();
        for k in kills {
            let robot = k.robot.get();
            if let Some(pid) = self.kids.signal(Role::Agent(robot), libc::SIGKILL) {
                self.log(tick, Event::AgentKilled { robot, pid });
            } else {
                eprintln!("launch: tick {tick}: --kill {robot}@{tick}: agent {robot} is not running");
            }
        }
    }
}

impl Supervise for Supervisor<'_> {
    /// Reaps exited children: a dead plant ends the run; a dead agent is restarted (after the
    /// back-off) if the policy says so.
    fn reap(&mut self, tick: u64, recorded: usize) -> Result<(), LaunchError> {
        let exited = self.kids.reap();
        if exited.is_empty() {
            return Ok(());
        }
        for (role, status) in exited {
            let id = match role {
                Role::Agent(id) => id,
                Role::Plant => {
                    return Err(LaunchError::PlantExited { tick, status: children::describe(status), recorded });
                }
                Role::Bridge => {
                    return Err(LaunchError::BridgeExited { tick, status: children::describe(status), recorded });
                }
            };
            // Only agents 1..=n are spawned, so every id is a robot of the run.
            let Ok(robot) = RobotId::new(id, self.restarts.len() as u32) else { continue };
            self.agent_exited(tick, robot, status);
        }
        // Free the dead agents' ports now, so that the plant sees them gone.
        let _ = ipc::remove_dead_nodes(self.domain);
        Ok(())
    }

    /// At the start of tick `tick`: restarts that are due, then the kills of this tick.
    fn on_tick(&mut self, tick: u64) -> Result<(), LaunchError> {
        self.restart_due(tick)?;
        self.inject_kills(tick);
        Ok(())
    }

    fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }
}
