//! The plant: simulates the robots and plays the sensor. Each tick it sends every agent its
//! sensing sample, collects their commands (until the tick's deadline in realtime mode, until all
//! are in in lockstep mode), integrates eq. (25) exactly over the period and reports the frame.

pub mod bus;
pub mod world;

use bus::{IoxBus, PlantBus, SocketBus};
use shared::clock::monotonic_ns;
use shared::ipc::{self, IpcError, JOIN_TIMEOUT, Wake};
use shared::messages::WheelSpeeds;
use shared::messages::launch_to_all::RunConfig;
use shared::messages::plant_to_agent::Sensing;
use shared::sockets::Transport;
use std::time::Duration;
use world::World;

/// Lockstep mode: the longest the plant waits for a command before it counts it missing.
pub const LOCKSTEP_COMMAND_TIMEOUT: Duration = Duration::from_secs(2);

/// Why the plant stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: String, waited: Duration },
    #[error("{transport} transport: {message}")]
    Socket { transport: &'static str, message: String },
}

/// Lockstep: how long the plant waits for a missing command before it checks the agent's liveness.
const LIVENESS_SLICE: Duration = Duration::from_millis(5);
/// How often the plant re-reads the node registry while an agent is believed dead, to notice its
/// return. (While all are alive it reads it only when a command is missing: reading the registry
/// costs hundreds of system calls.)
const REFRESH_DEAD: Duration = Duration::from_millis(5);

/// Which agents have a live iceoryx2 node (`agent-<id>`), from the domain's node registry.
struct Liveness {
    domain: String,
    alive: Vec<bool>,
    checked: std::time::Instant,
}

impl Liveness {
    fn new(domain: &str, n: usize) -> Self {
        Self { domain: domain.into(), alive: vec![true; n], checked: std::time::Instant::now() }
    }

    fn refresh_if_due(&mut self) {
        if !self.alive.iter().all(|a| *a) && self.checked.elapsed() >= REFRESH_DEAD {
            self.refresh();
        }
    }

    fn refresh(&mut self) {
        self.checked = std::time::Instant::now();
        let Ok(nodes) = ipc::list_nodes(&self.domain) else {
            return;
        };
        self.alive.iter_mut().for_each(|a| *a = false);
        let mut dead = false;
        for node in nodes {
            let Some(id) = node.name.strip_prefix("agent-").and_then(|s| s.parse::<usize>().ok()) else {
                continue;
            };
            if node.alive && (1..=self.alive.len()).contains(&id) {
                self.alive[id - 1] = true;
            }
            dead |= !node.alive;
        }
        if dead {
            // Remove the dead agents' ports, so that a subscriber count means a live subscriber.
            let _ = ipc::remove_dead_nodes(&self.domain);
        }
    }
}

/// Runs the plant of the run in `domain` until the launcher stops it, disappears, or SIGINT/SIGTERM.
pub fn run(domain: &str) -> Result<(), PlantError> {
    run_with(domain, Transport::Iceoryx2)
}

/// [`run`] with the samples of the cycle on `transport` (the benchmark's baselines); the run's
/// configuration always comes from the iceoryx2 blackboard.
pub fn run_with(domain: &str, transport: Transport) -> Result<(), PlantError> {
    let node = ipc::node(domain, "plant")?;
    let config = ipc::read_config(&node, JOIN_TIMEOUT)?
        .ok_or_else(|| PlantError::NoRun { domain: domain.into(), waited: JOIN_TIMEOUT })?;
    match transport {
        Transport::Iceoryx2 => cycle(IoxBus::new(&node, &config)?, &config, Some(domain)),
        t => cycle(SocketBus::new(domain, t)?, &config, None),
    }
}

/// The plant's cycle over any bus. `domain` is where to look up agent liveness (iceoryx2 only).
fn cycle<B: PlantBus>(mut bus: B, config: &RunConfig, domain: Option<&str>) -> Result<(), PlantError> {
    let n = config.robot_count as usize;
    let mut world = World::new(config);
    let mut liveness = domain.map(|d| Liveness::new(d, n));
    let mut expected = vec![true; n];
    let mut pending: Vec<Option<WheelSpeeds>> = vec![None; n];
    let mut latency: Vec<(u64, u64)> = vec![(0, 0); n];
    loop {
        if bus.wait(Duration::from_millis(500))? == Wake::Terminate {
            return Ok(());
        }
        let Some((tick, tick_received_ns)) = bus.take_tick()? else {
            // Commands that came too late for their tick wake us too: drop them.
            bus.drain_commands(&mut |_| ())?;
            if !ipc::process_alive(config.launcher_pid) {
                return Ok(());
            }
            continue;
        };
        if tick.stop != 0 {
            for i in 0..n {
                bus.send_sensing(i, Sensing { stop: 1, ..world.sensing(i as u32 + 1, tick.tick, tick.time_s) })?;
            }
            return Ok(());
        }

        let lockstep = tick.command_deadline_ns == 0;
        match (&mut liveness, lockstep) {
            (Some(live), true) => {
                // Wait only for agents that are alive and subscribed when their sample goes out;
                // the watchdog covers the others (a dead agent must never stall a lockstep run).
                live.refresh_if_due();
                for (i, e) in expected.iter_mut().enumerate() {
                    *e = live.alive[i] && bus.agent_connected(i);
                }
            }
            _ => expected.iter_mut().for_each(|e| *e = true),
        }
        for i in 0..n {
            let mut sample = world.sensing(i as u32 + 1, tick.tick, tick.time_s);
            sample.sent_ns = monotonic_ns();
            bus.send_sensing(i, sample)?;
        }

        pending.iter_mut().for_each(|p| *p = None);
        let deadline_ns = if tick.command_deadline_ns != 0 {
            tick.command_deadline_ns
        } else {
            monotonic_ns() + LOCKSTEP_COMMAND_TIMEOUT.as_nanos() as u64
        };
        let mut missing = expected.iter().filter(|e| **e).count();
        // Wait first, then read: a command already in makes the wait return at once.
        while missing > 0 {
            let now = monotonic_ns();
            if now >= deadline_ns {
                break;
            }
            let left = Duration::from_nanos(deadline_ns - now);
            let slice = if lockstep && liveness.is_some() { LIVENESS_SLICE.min(left) } else { left };
            if bus.wait(slice)? == Wake::Terminate {
                return Ok(());
            }
            let before = missing;
            bus.drain_commands(&mut |c| {
                let slot = c.robot_id as usize;
                if c.tick == tick.tick && (1..=n).contains(&slot) && pending[slot - 1].is_none() {
                    pending[slot - 1] = Some(c.wheels);
                    if expected[slot - 1] {
                        missing -= 1;
                    } else {
                        expected[slot - 1] = true;
                    }
                    latency[slot - 1] = (
                        c.sensing_received_ns.saturating_sub(c.sensing_sent_ns),
                        monotonic_ns().saturating_sub(c.sent_ns),
                    );
                }
            })?;
            if let Some(live) = liveness.as_mut().filter(|_| lockstep)
                && missing == before
                && monotonic_ns() >= now + slice.as_nanos() as u64
            {
                // Nothing came for a while: has a missing agent died?
                live.refresh();
                for i in 0..n {
                    if expected[i] && pending[i].is_none() && !live.alive[i] {
                        expected[i] = false;
                        missing -= 1;
                    }
                }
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
        bus.send_frame(&frame)?;
    }
}
