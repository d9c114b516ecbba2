//! The launcher's supervision of a running system: reaping exited children, restarting agents by
//! the restart policy after the back-off, killing hung agents, `--kill` and `--fault` injection,
//! and the events they leave in the recording. In lockstep the back-off counts ticks (the
//! back-off times the rate, at least one), and the tick after a restart waits for the new agent
//! to be up, so that a run with faults is the same run every time, on any machine.

use crate::error::LaunchError;
use crate::run::driver::Supervise;
use crate::run::plan::{Kill, Plan, PlannedFault, Restart};
use crate::run_folder::recording::{Event, FrameRecord};
use crate::supervision::children::{self, Children, Role};
use crate::supervision::hangs::HangWatch;
use ipc;
use ipc::Domain;
use ipc::monotonic_ns;
use messages::RobotId;
use std::path::Path;
use std::time::Instant;

/// How long the supervision waits for an agent it sent SIGKILL to be reaped.
const KILL_REAP: std::time::Duration = std::time::Duration::from_secs(1);
/// How long a lockstep tick waits for a restarted agent to be up (as long as the start of a run
/// waits for every process).
const RESTART_READY: std::time::Duration = std::time::Duration::from_secs(10);

/// When an agent is due to be started again.
#[derive(Debug, Clone, Copy)]
enum Due {
    /// Realtime: at this instant.
    At(Instant),
    /// Lockstep: at the start of this tick.
    Tick(u64),
}

/// A back-off of `backoff_s` at `rate_hz` in ticks: rounded up, and at least the next tick.
pub(crate) fn backoff_ticks(backoff_s: f64, rate_hz: f64) -> u64 {
    ((backoff_s * rate_hz - 1e-9).ceil().max(1.0)) as u64
}

/// Restarts agents by the scenario's policy, injects `--kill`s, and collects what it did.
pub(crate) struct Supervisor<'a> {
    kids: &'a mut Children,
    restart: Restart,
    bins: &'a Path,
    domain: &'a Domain,
    /// The run's event kind: dead agents' ports are removed as ports of this kind.
    event_kind: ipc::EventKind,
    /// Restarts so far, robot i at index i − 1.
    restarts: Vec<u32>,
    /// When each robot's agent is due to be started again.
    due: Vec<Option<Due>>,
    /// Lockstep: the back-off in ticks; realtime: `None` (the back-off is time).
    backoff_ticks: Option<u64>,
    /// Whether robot N's restarted agent is up (its sensing has a subscriber again).
    ready: Box<dyn Fn(RobotId) -> bool + 'a>,
    kills: &'a [Kill],
    faults: &'a [PlannedFault],
    /// Each robot's controller parameters.
    params: Vec<&'a scenario::params::Params>,
    /// Which agents answer nothing.
    hangs: HangWatch,
    /// Events since the last recorded frame.
    events: Vec<Event>,
}

/// The arguments after `--id N --domain D` that agent `robot` is started with: its `--fault`,
/// and its controller's `--params JSON` when the scenario gives it any.
pub(crate) fn agent_args(faults: &[PlannedFault], params: &scenario::params::Params, robot: RobotId) -> Vec<String> {
    let mut args = match faults.iter().find(|f| f.robot == robot) {
        Some(f) => vec!["--fault".into(), f.kind.as_str().into(), "--fault-from".into(), f.tick.to_string()],
        None => Vec::new(),
    };
    if !params.is_empty() {
        args.extend(["--params".to_string(), params.json().to_string()]);
    }
    args
}

impl<'a> Supervisor<'a> {
    /// Supervises the agents `kids` runs (started just before); their silence counts from now.
    pub(crate) fn new(
        plan: &'a Plan,
        kids: &'a mut Children,
        bins: &'a Path,
        ready: Box<dyn Fn(RobotId) -> bool + 'a>,
    ) -> Self {
        let n = plan.scenario.robots.len();
        // As many refused commands in a row as the hang timeout holds ticks make an agent faulty.
        let refused_limit = (plan.hang_timeout.as_secs_f64() * plan.scenario.rate_hz).ceil() as u64;
        let mut hangs = HangWatch::new(n, u64::try_from(plan.hang_timeout.as_nanos()).unwrap_or(u64::MAX))
            .with_refused_limit(refused_limit);
        let now = monotonic_ns();
        for robot in plan.robots().filter(|r| kids.pid_of(Role::Agent(r.get())).is_some()) {
            hangs.started(robot, now);
        }
        Self {
            kids,
            restart: plan.restart,
            bins,
            domain: &plan.domain,
            event_kind: plan.events,
            restarts: vec![0; n],
            due: vec![None; n],
            backoff_ticks: (plan.mode == crate::run_folder::recording::Mode::Lockstep)
                .then(|| backoff_ticks(plan.restart.backoff.as_secs_f64(), plan.scenario.rate_hz)),
            ready,
            kills: &plan.kills,
            faults: &plan.faults,
            params: plan.scenario.robots.iter().map(|r| &r.params).collect(),
            hangs,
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
        self.hangs.ended(robot);
        self.log(tick, Event::AgentExited { robot: robot.get(), status: children::describe(status), clean });
        if !self.restart.policy.restarts(clean) {
            return;
        }
        let i = robot.index();
        if self.restarts[i] < self.restart.max_restarts {
            self.due[i] = Some(match self.backoff_ticks {
                Some(n) => Due::Tick(tick + n),
                None => Due::At(Instant::now() + self.restart.backoff),
            });
        } else {
            self.log(tick, Event::RestartsExhausted { robot: robot.get(), restarts: self.restarts[i] });
        }
    }

    /// Starts the agents whose back-off is over.
    fn restart_due(&mut self, tick: u64) -> Result<(), LaunchError> {
        let now = Instant::now();
        for i in 0..self.due.len() {
            let due = match self.due[i] {
                Some(Due::At(t)) => t <= now,
                Some(Due::Tick(k)) => k <= tick,
                None => false,
            };
            if due {
                self.due[i] = None;
                let robot = RobotId::from_index(i);
                let role = Role::Agent(robot.get());
                let args = agent_args(self.faults, self.params[i], robot);
                let pid = self
                    .kids
                    .spawn_with(role, self.bins, self.domain, &args)
                    .map_err(|source| LaunchError::Spawn { role, source })?;
                self.hangs.started(robot, monotonic_ns());
                self.restarts[i] += 1;
                self.log(tick, Event::AgentRestarted { robot: robot.get(), attempt: self.restarts[i], pid });
                if self.backoff_ticks.is_some() {
                    self.await_up(robot, pid);
                }
            }
        }
        Ok(())
    }

    /// Lockstep: waits until the restarted agent of `robot` is up (its sensing subscribed), so
    /// that this tick is its first, whatever the machine's speed; at most [`RESTART_READY`], and
    /// not past its exit or a termination request (the tick then goes on without it).
    fn await_up(&self, robot: RobotId, pid: u32) {
        let start = Instant::now();
        while !(self.ready)(robot)
            && start.elapsed() < RESTART_READY
            && !ipc::termination_requested()
            && ipc::process_alive(pid)
        {
            std::thread::sleep(std::time::Duration::from_micros(200));
        }
    }

    /// Sends SIGKILL to the agents `--kill` names for this tick, and reaps them.
    fn inject_kills(&mut self, tick: u64) {
        let kills: Vec<Kill> = self.kills.iter().filter(|k| k.tick == tick).copied().collect();
        for k in kills {
            let robot = k.robot.get();
            if let Some((pid, exit)) = self.kids.kill_and_reap(Role::Agent(robot), KILL_REAP) {
                self.hangs.ended(k.robot);
                self.log(tick, Event::AgentKilled { robot, pid });
                self.killed_exit(tick, k.robot, exit);
            } else {
                eprintln!("launch: tick {tick}: --kill {robot}@{tick}: agent {robot} is not running");
            }
        }
    }

    /// Kills (SIGKILL: a stopped process cannot catch it) the agents of ours that answered
    /// nothing for the hang timeout, and reaps them; the policy then restarts them.
    fn kill_hung(&mut self, tick: u64) {
        for (robot, silent_ns) in self.hangs.hung() {
            self.hangs.ended(robot);
            // Only our own children: an agent started by hand is the user's to end.
            if let Some((pid, exit)) = self.kids.kill_and_reap(Role::Agent(robot.get()), KILL_REAP) {
                self.log(tick, Event::AgentHung { robot: robot.get(), pid, silent_ms: silent_ns / 1_000_000 });
                self.killed_exit(tick, robot, exit);
            }
        }
        for (robot, refused) in self.hangs.refusing() {
            self.hangs.ended(robot);
            if let Some((pid, exit)) = self.kids.kill_and_reap(Role::Agent(robot.get()), KILL_REAP) {
                self.log(tick, Event::AgentRefused { robot: robot.get(), pid, refused });
                self.killed_exit(tick, robot, exit);
            }
        }
    }

    /// The exit of an agent this tick killed, reaped at once: its event and restart now, in the
    /// frame of the kill, and its ports freed so that the plant sees it gone. (One that takes
    /// longer than [`KILL_REAP`] to die is reaped by a later tick's supervision.)
    fn killed_exit(&mut self, tick: u64, robot: RobotId, exit: Option<std::process::ExitStatus>) {
        if let Some(status) = exit {
            self.agent_exited(tick, robot, status);
            let _ = ipc::remove_dead_nodes(self.domain, self.event_kind);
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
                    let status = children::describe(status);
                    return Err(match self.kids.model_program.as_deref() {
                        // The plant stops when its model program fails a step: the plant's line
                        // above says how.
                        Some(argv) => {
                            LaunchError::PlantModelFailed { program: children::shown(argv), tick, status, recorded }
                        }
                        None => LaunchError::PlantExited { tick, status, recorded },
                    });
                }
                Role::Model => {
                    let program = self.kids.model_program.as_deref().map(children::shown).unwrap_or_default();
                    let status = children::describe(status);
                    return Err(LaunchError::PlantModelExited { program, tick, status, recorded });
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
        let _ = ipc::remove_dead_nodes(self.domain, self.event_kind);
        Ok(())
    }

    /// At the start of tick `tick`: restarts that are due, the kills of this tick, hung agents.
    fn on_tick(&mut self, tick: u64) -> Result<(), LaunchError> {
        self.restart_due(tick)?;
        self.inject_kills(tick);
        self.kill_hung(tick);
        Ok(())
    }

    fn on_frame(&mut self, frame: &FrameRecord) {
        self.hangs.on_frame(frame);
    }

    fn plant_paused(&mut self) -> bool {
        self.kids.is_stopped(Role::Plant)
    }

    fn take_logs(&mut self) -> Vec<crate::run_folder::recording::LogRecord> {
        self.kids.output.as_ref().map(|o| o.take()).unwrap_or_default()
    }

    fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }
}
