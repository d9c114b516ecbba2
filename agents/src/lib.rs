//! The agent: robot i's controller. It joins a running system knowing only its robot id and the
//! domain, takes the run's parameters from the launcher's blackboard, and answers every sensing
//! sample of its robot with a wheel command (Algorithm 1 of the paper).

use nalgebra::Vector2;
use shared::clock::monotonic_ns;
use shared::control::{LawParams, NeighbourSense, algorithm1};
use shared::ipc::{self, IpcError, JOIN_TIMEOUT, Wake};
use shared::kinematics::DiffDrive;
use shared::messages::WheelSpeeds;
use shared::messages::agent_to_plant::WheelCommand;
use shared::messages::launch_to_all::RunConfig;
use shared::messages::plant_to_agent::Sensing;
use shared::sockets::{Endpoint, Peer, Transport, Wire, socket_dir};
use std::time::Duration;

/// Why an agent stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: String, waited: Duration },
    #[error("`--id {id}`: the run in domain `{domain}` has robots 1 to {count}")]
    UnknownId { id: u32, domain: String, count: u32 },
    #[error("{transport} transport: {message}")]
    Socket { transport: &'static str, message: String },
    #[error(
        "agent {id} is already running in domain `{domain}` (pid {pid}); two controllers must never drive one robot"
    )]
    Duplicate { id: u32, domain: String, pid: u32 },
}

/// The controller's parameters, from the run's configuration.
#[derive(Debug, Clone, Copy)]
pub struct Controller {
    pub law: LawParams,
    pub robot: DiffDrive,
}

impl Controller {
    pub fn from_config(config: &RunConfig) -> Self {
        Self {
            law: LawParams { gain: config.gain, velocity_mps: Vector2::from(config.velocity_mps) },
            robot: DiffDrive {
                axle_track_m: config.axle_track_m,
                lookahead_m: config.lookahead_m,
                max_wheel_speed_mps: config.max_wheel_speed_mps,
            },
        }
    }

    /// The wheel command for one sensing sample. Outside the law's domain (a neighbour's control
    /// point on top of this robot's, or a non-finite reading) the robot stops.
    pub fn command(&self, sensing: &Sensing) -> Result<WheelSpeeds, shared::control::ControlError> {
        let mut buf = [NeighbourSense { id: 0, displacement_m: Vector2::zeros(), desired_distance_m: 0.0 };
            shared::MAX_NEIGHBOURS];
        let neighbours = sensing.neighbours();
        for (slot, n) in buf.iter_mut().zip(neighbours) {
            *slot = NeighbourSense {
                id: n.id,
                displacement_m: Vector2::from(n.displacement_m),
                desired_distance_m: n.desired_distance_m,
            };
        }
        algorithm1(&sensing.pose, &buf[..neighbours.len()], &self.law, &self.robot)
    }
}

/// Runs agent `id` in `domain` until the run ends, the launcher disappears, or SIGINT/SIGTERM.
pub fn run(id: u32, domain: &str) -> Result<(), AgentError> {
    run_with(id, domain, Transport::Iceoryx2)
}

/// [`run`] with the samples of the cycle on `transport` (the benchmark's baselines); the run's
/// configuration always comes from the iceoryx2 blackboard.
pub fn run_with(id: u32, domain: &str, transport: Transport) -> Result<(), AgentError> {
    let node = ipc::node(domain, &format!("agent-{id}"))?;
    let config = ipc::read_config(&node, JOIN_TIMEOUT)?
        .ok_or_else(|| AgentError::NoRun { domain: domain.into(), waited: JOIN_TIMEOUT })?;
    if id == 0 || id > config.robot_count {
        return Err(AgentError::UnknownId { id, domain: domain.into(), count: config.robot_count });
    }
    let _lock = ipc::lock_agent(domain, id)?.map_err(|pid| AgentError::Duplicate { id, domain: domain.into(), pid })?;
    let controller = Controller::from_config(&config);
    match transport {
        Transport::Iceoryx2 => {
            // The publisher first: once the plant sees our subscriber it expects our commands.
            let commands = ipc::command_channel(&node)?.sender()?;
            let sensing = ipc::sensing_channel(&node, id)?.receiver()?;
            let waitset = ipc::waitset()?;
            let _guard = waitset
                .attach_notification(sensing.listener())
                .map_err(|e| IpcError::Iceoryx { what: "attach listener".into(), detail: format!("{e:?}") })?;
            serve(
                id,
                &controller,
                config.launcher_pid,
                |timeout| {
                    if ipc::wait(&waitset, timeout)? == Wake::Terminate {
                        return Ok(Step::Terminate);
                    }
                    let mut latest: Option<(Sensing, u64)> = None;
                    sensing.drain(|s| latest = Some((s, monotonic_ns())))?;
                    Ok(latest.map_or(Step::Idle, |(s, t)| Step::Sample(s, t)))
                },
                |c| Ok(commands.send(c)?),
            )
        }
        t => {
            let sock = |e: std::io::Error| AgentError::Socket { transport: t.as_str(), message: e.to_string() };
            let end = std::cell::RefCell::new(
                Endpoint::client(&socket_dir(domain), t, Peer::Agent(id), JOIN_TIMEOUT).map_err(sock)?,
            );
            serve(
                id,
                &controller,
                config.launcher_pid,
                |timeout| {
                    let mut end = end.borrow_mut();
                    match end.wait(timeout) {
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => return Ok(Step::Terminate),
                        r => r.map_err(sock)?,
                    }
                    let mut latest = None;
                    end.drain(|m| {
                        if let Wire::Sensing(s) = m {
                            latest = Some((s, monotonic_ns()));
                        }
                    })
                    .map_err(sock)?;
                    Ok(latest.map_or(Step::Idle, |(s, t)| Step::Sample(s, t)))
                },
                |c| end.borrow_mut().send(Peer::Plant, &Wire::Command(c)).map_err(sock),
            )
        }
    }
}

/// What one wait of the agent brought.
// Returned once per tick by value; boxing the sample would allocate per tick.
#[allow(clippy::large_enum_variant)]
enum Step {
    /// The newest sensing sample, with when it was received (ns).
    Sample(Sensing, u64),
    /// Nothing yet.
    Idle,
    /// SIGINT or SIGTERM.
    Terminate,
}

/// The agent's loop over any transport: answer every newest sample with a command.
fn serve(
    id: u32,
    controller: &Controller,
    launcher_pid: u32,
    mut next: impl FnMut(Duration) -> Result<Step, AgentError>,
    mut send: impl FnMut(WheelCommand) -> Result<(), AgentError>,
) -> Result<(), AgentError> {
    loop {
        let (sample, received_ns) = match next(Duration::from_millis(500))? {
            Step::Terminate => return Ok(()),
            Step::Idle => {
                if !ipc::process_alive(launcher_pid) {
                    return Ok(());
                }
                continue;
            }
            Step::Sample(s, t) => (s, t),
        };
        if sample.stop != 0 {
            return Ok(());
        }
        let wheels = controller.command(&sample).unwrap_or_else(|e| {
            eprintln!("agent {id}: tick {}: {e}; stopping the robot", sample.tick);
            WheelSpeeds::ZERO
        });
        send(WheelCommand {
            tick: sample.tick,
            robot_id: id,
            _reserved: 0,
            wheels,
            sensing_sent_ns: sample.sent_ns,
            sensing_received_ns: received_ns,
            sent_ns: monotonic_ns(),
        })?;
    }
}
