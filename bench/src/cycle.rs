//! The lockstep cycle of the real system (launcher tick → plant → agents → plant → frame at the
//! launcher), over iceoryx2 and over the two socket transports, with the same plant and agent
//! processes and the same samples.

use super::sockets::{Endpoint, Peer, Transport, Wire, socket_dir};
use crate::error::BenchError;
use ipc::Domain;
use ipc::monotonic_ns;
use ipc::{self, ConfigBoard, IpcNode};
use launch::LaunchError;
use launch::run::tick_link::{Awaited, IoxTickLink, TickLink};
use launch::supervision::children::{Children, Role};
use messages::RobotId;
use messages::launch_to_plant::Tick;
use messages::plant_to_launch::CommandSource;
use scenario::Scenario;
use std::path::Path;
use std::time::{Duration, Instant};

/// How long a cycle may take before the benchmark gives up on a transport.
const CYCLE_TIMEOUT: Duration = Duration::from_secs(5);

/// The launcher's end of one transport.
// One per system, built once.
#[allow(clippy::large_enum_variant)]
enum Link {
    Iox(IoxTickLink),
    Socket(Endpoint),
    Futex(super::futex::FutexLink),
}

/// One complete system (plant and agents as processes) on one transport, in its own domain.
pub struct System {
    pub transport: Transport,
    domain: Domain,
    link: Link,
    // Kept alive for the run's configuration blackboard; dropped after the link.
    _board: ConfigBoard,
    _node: IpcNode,
    kids: Children,
    tick: u64,
    time_s: f64,
    /// The scenario's period, s.
    dt_s: f64,
}

/// One measured cycle.
#[derive(Debug, Clone, Copy)]
pub struct Cycle {
    /// Launcher tick sent → frame received, ns.
    pub cycle_ns: u64,
    /// Plant → agent and agent → plant hops of each robot, ns.
    pub hops: [(u64, u64); messages::MAX_ROBOTS],
    pub robots: usize,
    /// Every command of the cycle arrived (none held or stopped).
    pub all_fresh: bool,
}

impl System {
    /// Starts the plant and one agent per robot of `scenario` on `transport`.
    pub fn start(scenario: &Scenario, transport: Transport, domain: Domain, bins: &Path) -> Result<Self, BenchError> {
        let kind = transport.event_kind();
        let _ = ipc::remove_dead_nodes(&domain, kind);
        let _ = ipc::remove_domain_files(&domain);
        // The board says the kind; the plant and the agents join with it.
        let node = ipc::node(&domain, "launch", kind)?;
        let board = ipc::create_config_board(&node, scenario.run_config(std::process::id()))?;
        let n = scenario.robots.len() as u32;
        let sock = |e: std::io::Error| BenchError::Failed { what: format!("{} transport: {e}", transport.as_str()) };
        let mut kids = Children::default();
        let spawn = |kids: &mut Children, role: Role| {
            spawn_peer(kids, role, bins, &domain, transport).map_err(|source| LaunchError::Spawn { role, source })
        };
        let link = match transport {
            Transport::Iceoryx2 | Transport::Iceoryx2Futex => {
                let link =
                    IoxTickLink::new(ipc::tick_channel(&node)?.sender()?, ipc::frame_channel(&node)?.receiver()?)?;
                spawn(&mut kids, Role::Plant)?;
                Link::Iox(link)
            }
            Transport::Floor => {
                // Bind our socket before the plant sends its first frame.
                let end =
                    Endpoint::client(&socket_dir(&domain), transport, Peer::Launch, Duration::ZERO).map_err(sock)?;
                spawn(&mut kids, Role::Plant)?;
                Link::Socket(end)
            }
            Transport::Futex => {
                // The board exists before the processes that map it.
                let link = super::futex::FutexLink::create(&domain).map_err(sock)?;
                spawn(&mut kids, Role::Plant)?;
                Link::Futex(link)
            }
            Transport::Baseline => {
                // The plant listens; connect once it is up.
                spawn(&mut kids, Role::Plant)?;
                let timeout = Duration::from_secs(10);
                Link::Socket(Endpoint::client(&socket_dir(&domain), transport, Peer::Launch, timeout).map_err(sock)?)
            }
        };
        for id in 1..=n {
            spawn(&mut kids, Role::Agent(id))?;
        }
        let mut sys = Self {
            transport,
            domain,
            link,
            _board: board,
            _node: node,
            kids,
            tick: 0,
            time_s: 0.0,
            dt_s: scenario.dt_s(),
        };
        sys.wait_ready(n)?;
        Ok(sys)
    }

    /// Whether every process is up and connected, as far as this end can see.
    fn connected(&self, robots: u32) -> Result<bool, BenchError> {
        Ok(match self.transport {
            Transport::Iceoryx2 | Transport::Iceoryx2Futex => {
                let node = &self._node;
                ipc::tick_channel(node)?.subscribers() > 0
                    && ipc::frame_channel(node)?.publishers() > 0
                    && ipc::command_channel(node, RobotId::from_index(0))?.subscribers() > 0
                    && RobotId::all(robots as usize)
                        .all(|id| ipc::sensing_channel(node, id).is_ok_and(|c| c.subscribers() > 0))
            }
            Transport::Floor => {
                let dir = socket_dir(&self.domain);
                dir.join("plant.sock").exists() && (1..=robots).all(|id| dir.join(format!("agent-{id}.sock")).exists())
            }
            // We are connected to the plant; the agents' connections show in the first cycles.
            Transport::Baseline => true,
            Transport::Futex => match &self.link {
                Link::Futex(l) => l.connected(robots as usize),
                _ => false,
            },
        })
    }

    /// Waits until the processes are connected, then runs cycles until 20 in a row have every
    /// command fresh.
    fn wait_ready(&mut self, robots: u32) -> Result<(), BenchError> {
        let start = Instant::now();
        while !self.connected(robots)? {
            if start.elapsed() > Duration::from_secs(20) {
                return Err(BenchError::Failed {
                    what: format!("{}: the processes did not connect within 20 s", self.transport.as_str()),
                });
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let mut fresh_in_a_row = 0;
        while fresh_in_a_row < 20 {
            if start.elapsed() > Duration::from_secs(20) {
                return Err(BenchError::Failed {
                    what: format!("{}: the {robots} agents did not all answer within 20 s", self.transport.as_str()),
                });
            }
            if let Some(exited) = self.kids.reap().first() {
                return Err(BenchError::Failed {
                    what: format!(
                        "{}: the {} exited ({})",
                        self.transport.as_str(),
                        exited.0,
                        launch::supervision::children::describe(exited.1)
                    ),
                });
            }
            // Give stream agents a moment to connect before the first samples go out.
            std::thread::sleep(Duration::from_millis(if fresh_in_a_row == 0 { 10 } else { 0 }));
            let c = self.cycle()?;
            fresh_in_a_row = if c.all_fresh { fresh_in_a_row + 1 } else { 0 };
        }
        Ok(())
    }

    /// One lockstep cycle.
    pub fn cycle(&mut self) -> Result<Cycle, BenchError> {
        let k = self.tick;
        self.tick += 1;
        self.time_s = k as f64 * self.dt_s;
        let tick = Tick::new(k, self.time_s, 0, ipc::monotonic_ns());
        let deadline = Instant::now() + CYCLE_TIMEOUT;
        let transport = self.transport;
        let fail = move |what: String| BenchError::Failed { what: format!("{}: {what}", transport.as_str()) };
        let (frame, received_ns) = match &mut self.link {
            Link::Iox(link) => {
                link.send_tick(tick)?;
                match link.await_frame(k, CYCLE_TIMEOUT, || Ok(false))? {
                    Awaited::Frame { frame, received_ns } => (frame, received_ns),
                    Awaited::TimedOut => return Err(fail(format!("no frame for tick {k} within {CYCLE_TIMEOUT:?}"))),
                    Awaited::Interrupted => return Err(BenchError::Failed { what: "interrupted".into() }),
                }
            }
            Link::Futex(link) => {
                link.send_tick(tick);
                match link.await_frame(k, CYCLE_TIMEOUT) {
                    Ok(Some(got)) => got,
                    Ok(None) => return Err(fail(format!("no frame for tick {k} within {CYCLE_TIMEOUT:?}"))),
                    Err(_) => return Err(BenchError::Failed { what: "interrupted".into() }),
                }
            }
            Link::Socket(end) => {
                end.send(Peer::Plant, &Wire::Tick(tick)).map_err(|e| fail(e.to_string()))?;
                loop {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Err(fail(format!("no frame for tick {k} within {CYCLE_TIMEOUT:?}")));
                    }
                    end.wait(left).map_err(|e| fail(e.to_string()))?;
                    let mut got = None;
                    end.drain(|m| {
                        if let Wire::Frame(f) = m
                            && f.tick == k
                        {
                            got = Some((*f, monotonic_ns()));
                        }
                    })
                    .map_err(|e| fail(e.to_string()))?;
                    if let Some(g) = got {
                        break g;
                    }
                }
            }
        };
        let robots = frame.robots();
        let mut hops = [(0, 0); messages::MAX_ROBOTS];
        for (h, r) in hops.iter_mut().zip(robots) {
            *h = (r.sensing_latency_ns, r.command_latency_ns);
        }
        Ok(Cycle {
            cycle_ns: received_ns.saturating_sub(tick.sent_ns),
            hops,
            robots: robots.len(),
            all_fresh: robots.iter().all(|r| r.command == CommandSource::Fresh as u8),
        })
    }

    /// The context switches of the system's processes so far (the launcher's end is this thread).
    pub fn switches(&self, robots: usize) -> crate::switches::CycleSwitches {
        use crate::switches::{CycleSwitches, Switches, of_process, of_this_thread};
        let of = |role| self.kids.pid_of(role).map_or(Switches::default(), of_process);
        let mut agents = Switches::default();
        for id in 1..=robots as u32 {
            agents += of(Role::Agent(id));
        }
        CycleSwitches { launch: of_this_thread(), plant: of(Role::Plant), agents }
    }

    /// The CPU time of the system's processes so far (the launcher's end is this thread), ns.
    pub fn cpu_ns(&self, robots: usize) -> crate::switches::CycleCpu {
        use crate::switches::{CycleCpu, cpu_ns_of_process, cpu_ns_of_this_thread};
        let of = |role| self.kids.pid_of(role).map_or(0, cpu_ns_of_process);
        let agents = (1..=robots as u32).map(|id| of(Role::Agent(id))).sum();
        CycleCpu { launch: cpu_ns_of_this_thread(), plant: of(Role::Plant), agents }
    }

    /// Stops the processes and removes the domain's files.
    pub fn stop(mut self) {
        let stop = Tick::stop(self.tick, self.time_s);
        match &mut self.link {
            Link::Iox(link) => {
                let _ = link.send_tick(stop);
            }
            Link::Socket(end) => {
                let _ = end.send(Peer::Plant, &Wire::Tick(stop));
            }
            Link::Futex(link) => {
                link.send_tick(stop);
            }
        }
        self.kids.shutdown(Duration::from_secs(2));
        let domain = self.domain.clone();
        let kind = self.transport.event_kind();
        drop(self);
        let _ = ipc::remove_dead_nodes(&domain, kind);
        let _ = ipc::remove_domain_files(&domain);
        let _ = std::fs::remove_dir_all(socket_dir(&domain));
        super::futex::remove_board(&domain);
    }
}

/// Starts `role` of a system on `transport`: the real `plant` or `agent` binary over iceoryx2, or
/// `bench peer` running the same loops over a socket transport.
fn spawn_peer(
    kids: &mut Children,
    role: Role,
    bins: &Path,
    domain: &Domain,
    transport: Transport,
) -> std::io::Result<u32> {
    if matches!(transport, Transport::Iceoryx2 | Transport::Iceoryx2Futex) {
        // The real binaries: they read the event kind from the run's board.
        return kids.spawn(role, bins, domain);
    }
    let who = match role {
        Role::Plant => "plant".to_string(),
        Role::Agent(id) => format!("agent:{id}"),
        // The bridge has no socket transport: the benchmark starts it only over iceoryx2.
        Role::Bridge => "bridge".to_string(),
        // A model program of the user's speaks only iceoryx2.
        Role::Model => "plant-model".to_string(),
    };
    let args = ["peer", "--role", &who, "--transport", transport.as_str(), "--domain", domain.as_str()];
    kids.spawn_program(role, &bins.join("bench"), &args.map(String::from))
}
