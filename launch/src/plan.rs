//! Parse once, then only checked types: the command line's raw [`RunOptions`] and the scenario
//! become one checked [`Plan`] (validated scenario, durations that fit a `Duration`, kills checked
//! against the robots and the ticks), which the run and the Monte-Carlo study take.

use crate::error::LaunchError;
use crate::record::Mode;
use shared::ids::{Domain, RobotId};
use shared::scenario::{RestartPolicy, Scenario};
use shared::seconds::{positive_seconds, seconds};
use std::path::PathBuf;
use std::time::Duration;

/// What to run, as given: not yet checked.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The scenario file; the built-in default (the paper's Section 4) when `None`.
    pub scenario: Option<PathBuf>,
    pub mode: Mode,
    /// Overrides the scenario's `duration_s`.
    pub duration_s: Option<f64>,
    /// The run folder; `runs/<scenario>-<local time>` when `None`.
    pub out: Option<PathBuf>,
    /// Names the run's iceoryx2 prefix: runs in different domains never meet.
    pub domain: Domain,
    /// Print the live status line about once a second.
    pub status: bool,
    /// Draw the figures (errors, trajectories, wheels) into the run folder at the end.
    pub plots: bool,
    /// Overrides the scenario's `restart`, `max_restarts`, `restart_backoff_s`.
    pub restart: Option<RestartPolicy>,
    pub max_restarts: Option<u32>,
    pub restart_backoff_s: Option<f64>,
    /// Fault injection: SIGKILL agent `robot` when tick `tick` starts.
    pub kills: Vec<KillArg>,
    /// Agents on other hosts, behind the Zenoh bridge (`--remote`).
    pub remote: Option<crate::remote::RemoteOptions>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            scenario: None,
            mode: Mode::Realtime,
            duration_s: None,
            out: None,
            domain: Domain::default_domain(),
            status: true,
            plots: true,
            restart: None,
            max_restarts: None,
            restart_backoff_s: None,
            kills: Vec::new(),
            remote: None,
        }
    }
}

/// `--kill ID@TICK` as written: the launcher sends SIGKILL to agent ID when tick TICK starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KillArg {
    pub robot: u32,
    pub tick: u64,
}

impl std::str::FromStr for KillArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let err = || format!("`{s}` is not ID@TICK (for example 2@100)");
        let (id, tick) = s.split_once('@').ok_or_else(err)?;
        Ok(KillArg { robot: id.trim().parse().map_err(|_| err())?, tick: tick.trim().parse().map_err(|_| err())? })
    }
}

/// A checked `--kill`: a robot of the run and a tick of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Kill {
    pub robot: RobotId,
    pub tick: u64,
}

/// When and how often a dead agent is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Restart {
    pub policy: RestartPolicy,
    pub max_restarts: u32,
    pub backoff: Duration,
}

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
    pub kills: Vec<Kill>,
    /// Agents on other hosts (checked against the robots).
    pub remote: Option<crate::remote::RemoteOptions>,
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
        if let Some(d) = opts.duration_s {
            positive_seconds("--duration", d)?;
            scenario.duration_s = d;
        }
        if let Some(p) = opts.restart {
            scenario.restart = p;
        }
        if let Some(m) = opts.max_restarts {
            scenario.max_restarts = m;
        }
        if let Some(b) = opts.restart_backoff_s {
            scenario.restart_backoff_s = b;
        }
        scenario.validate()?;
        let duration = positive_seconds("duration_s", scenario.duration_s)?;
        let restart = Restart {
            policy: scenario.restart,
            max_restarts: scenario.max_restarts,
            backoff: seconds("restart_backoff_s", scenario.restart_backoff_s)?,
        };
        let last_tick = scenario.last_tick(scenario.duration_s);
        let kills: Vec<Kill> =
            opts.kills.iter().map(|k| check_kill(*k, scenario.robots.len(), last_tick)).collect::<Result<_, _>>()?;
        if let Some(r) = &opts.remote {
            r.validate(scenario.robots.len())?;
            if let Some(k) = kills.iter().find(|k| r.is_remote(k.robot.get())) {
                let why = "its agent runs on another host".to_string();
                return Err(LaunchError::BadKill { robot: k.robot.get(), tick: k.tick, why });
            }
        }
        Ok(Self {
            scenario,
            mode: opts.mode,
            duration,
            last_tick,
            out: opts.out.clone(),
            domain: opts.domain.clone(),
            status: opts.status,
            plots: opts.plots,
            restart,
            kills,
            remote: opts.remote.clone(),
        })
    }

    /// The robots of the run, in order.
    pub fn robots(&self) -> impl Iterator<Item = RobotId> {
        RobotId::all(self.scenario.robots.len())
    }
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
            (RunOptions { restart_backoff_s: Some(1e300), ..opts() }, "`restart_backoff_s`"),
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
        assert_eq!("2@100".parse(), Ok(KillArg { robot: 2, tick: 100 }));
        assert!("2-100".parse::<KillArg>().is_err());
    }
}
