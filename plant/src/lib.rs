//! The plant: simulates the robots and plays the sensor. Each tick it sends every agent its
//! sensing sample, collects their commands (until the tick's deadline in realtime mode, until all
//! are in in lockstep mode), integrates eq. (25) exactly over the period and reports the frame.

pub mod world;

use shared::clock::monotonic_ns;
use shared::ipc::{self, IpcError, Wake};
use shared::messages::WheelSpeeds;
use shared::messages::launch_to_plant::Tick;
use shared::messages::plant_to_agent::Sensing;
use std::time::Duration;
use world::World;

/// How long the plant waits for a run to appear in its domain.
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(10);
/// Lockstep mode: the longest the plant waits for a command before it counts it missing.
pub const LOCKSTEP_COMMAND_TIMEOUT: Duration = Duration::from_secs(2);

/// Why the plant stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: String, waited: Duration },
}

fn alive(pid: u32) -> bool {
    // SAFETY: kill with signal 0 only checks for existence and permission.
    pid != 0 && unsafe { libc::kill(pid as libc::pid_t, 0) } == 0
}

/// Runs the plant of the run in `domain` until the launcher stops it, disappears, or SIGINT/SIGTERM.
pub fn run(domain: &str) -> Result<(), PlantError> {
    let node = ipc::node(domain, "plant")?;
    let config = ipc::read_config(&node, JOIN_TIMEOUT)?
        .ok_or_else(|| PlantError::NoRun { domain: domain.into(), waited: JOIN_TIMEOUT })?;
    let n = config.robot_count as usize;
    let ticks = ipc::tick_channel(&node)?.receiver()?;
    let commands = ipc::command_channel(&node)?.receiver()?;
    let frames = ipc::frame_channel(&node)?.sender()?;
    let sensing = (1..=config.robot_count)
        .map(|id| ipc::sensing_channel(&node, id).and_then(|c| c.sender()))
        .collect::<Result<Vec<_>, _>>()?;
    let waitset = ipc::waitset()?;
    let attach = |l| {
        waitset
            .attach_notification(l)
            .map_err(|e| IpcError::Iceoryx { what: "attach listener".into(), detail: format!("{e:?}") })
    };
    let _tick_guard = attach(ticks.listener())?;
    let _command_guard = attach(commands.listener())?;

    let mut world = World::new(&config);
    let mut pending: Vec<Option<WheelSpeeds>> = vec![None; n];
    let mut latency: Vec<(u64, u64)> = vec![(0, 0); n];
    loop {
        if ipc::wait(&waitset, Duration::from_millis(500))? == Wake::Terminate {
            return Ok(());
        }
        let mut tick: Option<(Tick, u64)> = None;
        ticks.drain(|t| tick = Some((t, monotonic_ns())))?;
        let Some((tick, tick_received_ns)) = tick else {
            // Commands that came too late for their tick wake us too: drop them.
            commands.drain(|_| ())?;
            if !alive(config.launcher_pid) {
                return Ok(());
            }
            continue;
        };
        commands.drain(|_| ())?;
        if tick.stop != 0 {
            for s in &sensing {
                s.send(Sensing { stop: 1, ..world.sensing(1, tick.tick, tick.time_s) })?;
            }
            return Ok(());
        }

        for (i, s) in sensing.iter().enumerate() {
            let mut sample = world.sensing(i as u32 + 1, tick.tick, tick.time_s);
            sample.sent_ns = monotonic_ns();
            s.send(sample)?;
        }

        pending.iter_mut().for_each(|p| *p = None);
        let deadline_ns = if tick.command_deadline_ns != 0 {
            tick.command_deadline_ns
        } else {
            monotonic_ns() + LOCKSTEP_COMMAND_TIMEOUT.as_nanos() as u64
        };
        let mut missing = n;
        loop {
            commands.drain(|c| {
                let slot = c.robot_id as usize;
                if c.tick == tick.tick && (1..=n).contains(&slot) && pending[slot - 1].is_none() {
                    pending[slot - 1] = Some(c.wheels);
                    latency[slot - 1] = (
                        c.sensing_received_ns.saturating_sub(c.sensing_sent_ns),
                        monotonic_ns().saturating_sub(c.sent_ns),
                    );
                    missing -= 1;
                }
            })?;
            let now = monotonic_ns();
            if missing == 0 || now >= deadline_ns {
                break;
            }
            if ipc::wait(&waitset, Duration::from_nanos(deadline_ns - now))? == Wake::Terminate {
                return Ok(());
            }
        }

        let mut frame = world.step(tick.tick, tick.time_s, &pending);
        for (i, r) in frame.robots.iter_mut().take(n).enumerate() {
            if pending[i].is_some() {
                (r.sensing_latency_ns, r.command_latency_ns) = latency[i];
            }
        }
        frame.tick_received_ns = tick_received_ns;
        frame.sent_ns = monotonic_ns();
        frames.send(frame)?;
    }
}
