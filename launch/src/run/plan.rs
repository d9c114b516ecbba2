//! Parse once, then only checked types: the command line's raw [`RunOptions`] and the scenario
//! become one checked [`Plan`] (validated scenario, durations that fit a `Duration`, kills and
//! faults checked against the robots and the ticks), which the run and the Monte-Carlo study take.

use crate::error::LaunchError;
use crate::run_folder::recording::Mode;
use ipc::cli::FaultKind;
use ipc::{Domain, EventKind};
use messages::RobotId;
use scenario::Scenario;
use scenario::seconds::{positive_seconds, seconds};
use std::path::{Path, PathBuf};
use std::time::Duration;

pub use crate::run::options::{
    AgentArg, CONNECT_TIMEOUT_RANGE_S, FaultArg, KillArg, LogTimeArg, ParamArg, ProgramArg, RunOptions,
};

/// Puts each `--param` into its robot's `params` (a later one for the same key wins).
fn apply_params(scenario: &mut Scenario, params: &[ParamArg]) -> Result<(), LaunchError> {
    for p in params {
        let field = format!("`--param {}`", p.text);
        let n = scenario.robots.len();
        let Some(r) = (p.robot as usize).checked_sub(1).and_then(|i| scenario.robots.get_mut(i)) else {
            return Err(LaunchError::BadParam { why: format!("{field}: the run has robots 1 to {n}") });
        };
        r.params = r.params.set(&field, &p.key, &p.value).map_err(|e| LaunchError::BadParam { why: e.to_string() })?;
    }
    Ok(())
}

/// A checked `--fault`: a robot of the run, the fault, and a tick of the run it starts at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannedFault {
    pub robot: RobotId,
    pub kind: FaultKind,
    pub tick: u64,
}

/// A checked `--kill`: a robot of the run and a tick of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kill {
    pub robot: RobotId,
    pub tick: u64,
}

pub use crate::supervision::policy::Restart;

/// A run, checked: everything the launcher needs, nothing left to validate.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The scenario as run (command-line overrides applied), validated.
    pub scenario: Scenario,
    pub mode: Mode,
    /// Simulated time of the run.
    pub duration: Duration,
    /// The last tick N: ticks 0..=N are run.
    pub last_tick: u64,
    pub out: Option<PathBuf>,
    pub domain: Domain,
    pub status: bool,
    pub plots: bool,
    pub restart: Restart,
    /// An agent whose process lives but whose robot got no command for this long is killed as hung.
    pub hang_timeout: Duration,
    pub kills: Vec<Kill>,
    /// Where the processes run, checked against this machine.
    pub placement: crate::supervision::cpu_placement::Placement,
    /// At most one per robot (a robot's agent runs with one fault).
    pub faults: Vec<PlannedFault>,
    pub mcap: bool,
    pub live: Option<String>,
    pub log_time: LogTimeArg,
    /// Agents on other hosts (checked against the robots).
    pub remote: Option<crate::remote::RemoteOptions>,
    /// The run's event kind (`--events`, else the scenario's `events`, else socket).
    pub events: EventKind,
    /// How long the processes may take to connect before tick 0.
    pub connect_timeout: Duration,
}

impl Plan {
    /// Loads the scenario of `opts` (or the built-in one) and checks it with the overrides.
    pub fn new(opts: &RunOptions) -> Result<Self, LaunchError> {
        let scenario = match &opts.scenario {
            Some(p) => Scenario::load(p)?,
            None => Scenario::default_scenario(),
        };
        Self::from_scenario(scenario, opts)
    }

    /// Applies the overrides of `opts` to `scenario` (`opts.scenario` is not looked at) and
    /// checks everything: the Monte-Carlo study draws its scenarios this way.
    pub fn from_scenario(mut scenario: Scenario, opts: &RunOptions) -> Result<Self, LaunchError> {
        apply_overrides(&mut scenario, opts)?;
        let events = scenario.events.unwrap_or_default();
        scenario.validate()?;
        let duration = positive_seconds("duration_s", scenario.duration_s)?;
        let restart = Restart {
            policy: scenario.restart,
            max_restarts: scenario.max_restarts,
            backoff: seconds("restart_backoff_s", scenario.restart_backoff_s)?,
        };
        let last_tick = scenario.last_tick(scenario.duration_s);
        let placement = match &opts.cpus {
            Some(c) => crate::supervision::cpu_placement::Placement::resolve(Some(c), "--cpus", opts.rt_priority)?,
            None => crate::supervision::cpu_placement::Placement::resolve(
                scenario.cpus.as_ref(),
                "cpus =",
                opts.rt_priority,
            )?,
        };
        let hang_timeout = positive_seconds("hang_timeout_s", scenario.hang_timeout_s)?;
        let connect_timeout = match opts.connect_timeout_s {
            Some(s) => {
                scenario::limits::in_range(
                    "--connect-timeout",
                    s,
                    CONNECT_TIMEOUT_RANGE_S.0,
                    CONNECT_TIMEOUT_RANGE_S.1,
                )?;
                Duration::from_secs_f64(s)
            }
            None => crate::run::READY_TIMEOUT,
        };
        let faults = check_faults(&opts.faults, scenario.robots.len(), last_tick)?;
        if let Some(f) = faults.iter().find(|f| scenario.robots[f.robot.index()].agent.is_some()) {
            let why = format!("robot {} is driven by its own program; --fault is a feature of our agent", f.robot);
            return Err(LaunchError::BadFault { robot: f.robot.get(), kind: f.kind.as_str(), tick: f.tick, why });
        }
        let kills = check_kills(&opts.kills, scenario.robots.len(), last_tick)?;
        check_programs(&scenario)?;
        let remote = opts.remote.options();
        if let Some(r) = &remote {
            check_remote(r, &scenario, events, &kills)?;
        }
        Ok(Self {
            scenario,
            mode: opts.mode,
            duration,
            last_tick,
            out: opts.out.clone(),
            domain: opts.domain.clone(),
            status: !opts.quiet,
            plots: !opts.no_plots,
            restart,
            hang_timeout,
            kills,
            placement,
            faults,
            mcap: !opts.no_mcap,
            live: opts.live.clone(),
            log_time: opts.log_time,
            remote,
            events,
            connect_timeout,
        })
    }

    /// The fault agent `robot` runs with, if any.
    pub fn fault_of(&self, robot: RobotId) -> Option<PlannedFault> {
        self.faults.iter().find(|f| f.robot == robot).copied()
    }

    /// The robots of the run, in order.
    pub fn robots(&self) -> impl Iterator<Item = RobotId> {
        RobotId::all(self.scenario.robots.len())
    }
}

/// The command line's overrides of the scenario's keys, each checked naming its flag before the
/// scenario's checks would name its key.
fn apply_overrides(scenario: &mut Scenario, opts: &RunOptions) -> Result<(), LaunchError> {
    if let Some(d) = opts.duration_s {
        positive_seconds("--duration", d)?;
        scenario.duration_s = d;
    }
    if let Some(p) = opts.restart {
        scenario.restart = p;
    }
    if let Some(m) = opts.max_restarts {
        scenario::limits::count_at_most("--max-restarts", m, scenario::limits::MAX_RESTARTS)?;
        scenario.max_restarts = m;
    }
    if let Some(b) = opts.restart_backoff_s {
        scenario::check_backoff("--restart-backoff", b)?;
        scenario.restart_backoff_s = b;
    }
    if let Some(h) = opts.hang_timeout_s {
        scenario::check_hang_timeout("--hang-timeout", h, scenario.rate_hz)?;
        scenario.hang_timeout_s = h;
    }
    apply_agents(scenario, &opts.agents)?;
    if let Some(ProgramArg(argv)) = &opts.plant_model {
        scenario.plant.model = scenario::PlantModel::External;
        scenario.plant.program = Some(argv.clone());
    }
    apply_params(scenario, &opts.params)?;
    if let Some(k) = opts.events {
        scenario.events = Some(k);
    }
    Ok(())
}

/// A program that cannot be started (an agent's, the plant model's) is found before anything of
/// the run starts (exit 2), not by a restart loop once the plant and the other agents run.
fn check_programs(scenario: &Scenario) -> Result<(), LaunchError> {
    for (i, r) in scenario.robots.iter().enumerate() {
        if let Some(why) = r.agent.as_ref().and_then(|argv| match argv.as_slice() {
            // Robot driven from ROS 2: our ros2-bridge is its agent (outside the default build).
            [word] if word == ipc::cli::ROS2_AGENT => {
                let bridge = ipc::cli::bin_dir().join("ros2-bridge");
                (!bridge.is_file()).then(|| {
                    format!("`ros2` needs {}: build it with `cargo build --release -p ros2-bridge`", bridge.display())
                })
            }
            _ => program_problem(&argv[0]),
        }) {
            return Err(LaunchError::BadAgent { robot: i as u32 + 1, why });
        }
    }
    if let Some(argv) = crate::run::model_program(scenario)
        && let Some(why) = argv.first().and_then(|p| program_problem(p))
    {
        return Err(LaunchError::BadPlantModel { why: format!("= {argv:?}: {why}") });
    }
    Ok(())
}

/// Agents on other hosts: no program of ours for them, socket events, no `--kill` of theirs.
fn check_remote(
    r: &crate::remote::RemoteOptions,
    scenario: &Scenario,
    events: EventKind,
    kills: &[Kill],
) -> Result<(), LaunchError> {
    r.validate(scenario.robots.len())?;
    if let Some(i) =
        scenario.robots.iter().enumerate().position(|(i, s)| s.agent.is_some() && r.is_remote(i as u32 + 1))
    {
        let why = format!("robot {} runs on another host; its program is started there (`bridge --agent`)", i + 1);
        return Err(LaunchError::BadAgent { robot: i as u32 + 1, why });
    }
    if events == EventKind::Futex {
        let value = r.robots.iter().map(u32::to_string).collect::<Vec<_>>().join(",");
        let why = "remote agents join through the bridge, which waits on several channels at once (an iceoryx2 \
                   WaitSet), and only socket events can be waited on so: run with --events socket"
            .to_string();
        return Err(LaunchError::BadRemote { flag: "--remote", value, why });
    }
    if let Some(k) = kills.iter().find(|k| r.is_remote(k.robot.get())) {
        let why = "its agent runs on another host".to_string();
        return Err(LaunchError::BadKill { robot: k.robot.get(), tick: k.tick, why });
    }
    Ok(())
}

/// Why `program` (an agent's argv\[0\]) cannot be started, if it cannot: a path that does not
/// exist, is a folder or is not executable; a bare name found in no folder of `PATH`.
pub(crate) fn program_problem(program: &str) -> Option<String> {
    use std::os::unix::fs::PermissionsExt;
    let shown = scenario::name::printable(program);
    let executable = |p: &Path| std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0);
    if program.contains('/') {
        let p = Path::new(program);
        return match std::fs::metadata(p) {
            Err(e) => {
                Some(format!("the program `{shown}` cannot be started: {}", crate::run_folder::atomic::words(&e)))
            }
            Ok(m) if m.is_dir() => Some(format!("the program `{shown}` is a folder")),
            Ok(_) if !executable(p) => Some(format!("the program `{shown}` is not executable (chmod +x it)")),
            Ok(_) => None,
        };
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    if std::env::split_paths(&path).any(|d| executable(&d.join(program))) {
        None
    } else {
        Some(format!("the program `{shown}` is in no folder of PATH"))
    }
}

/// Puts each `--agent` into its robot's `agent` key (a later `--agent` for a robot wins).
fn apply_agents(scenario: &mut Scenario, agents: &[AgentArg]) -> Result<(), LaunchError> {
    for a in agents {
        let robot = RobotId::new(a.robot, scenario.robots.len() as u32).map_err(|e| LaunchError::BadAgent {
            robot: a.robot,
            why: format!("the scenario has robots 1 to {}", e.count),
        })?;
        if let Some(why) = scenario::agent_program_problem(&a.argv) {
            return Err(LaunchError::BadAgent { robot: a.robot, why });
        }
        scenario.robots[robot.index()].agent = Some(a.argv.clone());
    }
    Ok(())
}

fn check_kill(k: KillArg, robots: usize, last: u64) -> Result<Kill, LaunchError> {
    // Formations hold at most MAX_ROBOTS (16) robots: the count fits a u32.
    let robot = RobotId::new(k.robot, robots as u32).map_err(|e| LaunchError::BadKill {
        robot: k.robot,
        tick: k.tick,
        why: format!("the scenario has robots 1 to {}", e.count),
    })?;
    if k.tick > last {
        let why = format!("the run has ticks 0 to {last}");
        return Err(LaunchError::BadKill { robot: k.robot, tick: k.tick, why });
    }
    Ok(Kill { robot, tick: k.tick })
}

fn check_kills(kills: &[KillArg], robots: usize, last: u64) -> Result<Vec<Kill>, LaunchError> {
    let mut checked: Vec<Kill> = Vec::with_capacity(kills.len());
    for &k in kills {
        let kill = check_kill(k, robots, last)?;
        if checked.contains(&kill) {
            let why = "given twice (one kill per robot and tick)".to_string();
            return Err(LaunchError::BadKill { robot: k.robot, tick: k.tick, why });
        }
        checked.push(kill);
    }
    Ok(checked)
}

fn check_faults(faults: &[FaultArg], robots: usize, last: u64) -> Result<Vec<PlannedFault>, LaunchError> {
    let mut checked: Vec<PlannedFault> = Vec::with_capacity(faults.len());
    for &f in faults {
        let bad = |why: String| LaunchError::BadFault { robot: f.robot, kind: f.kind.as_str(), tick: f.tick, why };
        // Formations hold at most MAX_ROBOTS (16) robots: the count fits a u32.
        let robot = RobotId::new(f.robot, robots as u32)
            .map_err(|e| bad(format!("the scenario has robots 1 to {}", e.count)))?;
        if f.tick > last {
            return Err(bad(format!("the run has ticks 0 to {last}")));
        }
        if checked.iter().any(|c| c.robot == robot) {
            return Err(bad(format!("robot {robot} has a --fault already (one per robot)")));
        }
        checked.push(PlannedFault { robot, kind: f.kind, tick: f.tick });
    }
    Ok(checked)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> RunOptions {
        RunOptions { mode: Mode::Lockstep, ..RunOptions::default() }
    }

    #[test]
    fn overrides_are_checked_and_name_the_field() {
        let p = Plan::new(&RunOptions { duration_s: Some(2.0), restart_backoff_s: Some(0.5), ..opts() }).unwrap();
        assert_eq!((p.duration, p.last_tick), (Duration::from_secs(2), 40));
        assert_eq!(p.restart.backoff, Duration::from_millis(500));
        for (o, field) in [
            (RunOptions { restart_backoff_s: Some(1e300), ..opts() }, "`--restart-backoff`"),
            (RunOptions { restart_backoff_s: Some(f64::NAN), ..opts() }, "`--restart-backoff`"),
            (RunOptions { restart_backoff_s: Some(7200.0), ..opts() }, "`--restart-backoff`"),
            (RunOptions { max_restarts: Some(u32::MAX), ..opts() }, "`--max-restarts`"),
            (RunOptions { duration_s: Some(-3.0), ..opts() }, "`--duration`"),
            (RunOptions { duration_s: Some(f64::NAN), ..opts() }, "`--duration`"),
        ] {
            let e = Plan::new(&o).unwrap_err();
            assert!(e.is_bad_input() && e.to_string().contains(field), "{e}");
        }
        let mut s = Scenario::default_scenario();
        s.restart_backoff_s = 1e300;
        let e = Plan::from_scenario(s, &opts()).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("`restart_backoff_s`"), "{e}");
    }

    #[test]
    fn kills_are_checked_against_robots_and_ticks() {
        let kill = |robot, tick| RunOptions { kills: vec![KillArg { robot, tick }], ..opts() };
        let p = Plan::new(&kill(2, 400)).unwrap();
        assert_eq!(p.kills, [Kill { robot: RobotId::new(2, 3).unwrap(), tick: 400 }]);
        let e = Plan::new(&kill(4, 10)).unwrap_err().to_string();
        assert!(e.contains("`--kill 4@10`") && e.contains("robots 1 to 3"), "{e}");
        assert!(Plan::new(&kill(0, 10)).is_err());
        assert!(Plan::new(&kill(1, 401)).unwrap_err().to_string().contains("ticks 0 to 400"));
        let twice = RunOptions { kills: vec![KillArg { robot: 2, tick: 10 }; 2], ..opts() };
        let e = Plan::new(&twice).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("`--kill 2@10`: given twice"), "{e}");
        let two = RunOptions { kills: vec![KillArg { robot: 2, tick: 10 }, KillArg { robot: 2, tick: 11 }], ..opts() };
        assert_eq!(Plan::new(&two).unwrap().kills.len(), 2);
        assert_eq!("2@100".parse(), Ok(KillArg { robot: 2, tick: 100 }));
        assert!("2-100".parse::<KillArg>().is_err());
    }

    #[test]
    fn faults_and_the_hang_timeout_are_checked() {
        let fault = |s: &str| RunOptions { faults: vec![s.parse().unwrap()], ..opts() };
        let p = Plan::new(&fault("2:impostor@100")).unwrap();
        let two = RobotId::new(2, 3).unwrap();
        assert_eq!(p.fault_of(two), Some(PlannedFault { robot: two, kind: FaultKind::Impostor, tick: 100 }));
        assert_eq!(p.hang_timeout, Duration::from_secs(2));
        let e = Plan::new(&fault("4:nan@10")).unwrap_err();
        assert!(
            e.is_bad_input() && e.to_string().contains("`--fault 4:nan@10`") && e.to_string().contains("robots 1 to 3"),
            "{e}"
        );
        assert!(Plan::new(&fault("1:nan@401")).unwrap_err().to_string().contains("ticks 0 to 400"));
        let twice = RunOptions { faults: vec!["1:nan@1".parse().unwrap(), "1:impostor@2".parse().unwrap()], ..opts() };
        assert!(Plan::new(&twice).unwrap_err().to_string().contains("one per robot"));
        assert!("2:nan".parse::<FaultArg>().is_err());
        assert!("2:bogus@1".parse::<FaultArg>().unwrap_err().contains("nan or impostor"));
        assert_eq!("2:nan@100".parse(), Ok(FaultArg { robot: 2, kind: FaultKind::Nan, tick: 100 }));
        for h in [0.0, -1.0, f64::NAN, 1e300, 1e-300, 0.099] {
            let e = Plan::new(&RunOptions { hang_timeout_s: Some(h), ..opts() }).unwrap_err();
            assert!(e.is_bad_input() && e.to_string().contains("`--hang-timeout`"), "{e}");
        }
        let p = Plan::new(&RunOptions { hang_timeout_s: Some(0.5), ..opts() }).unwrap();
        assert_eq!(p.hang_timeout, Duration::from_millis(500));
    }
}
