//! Context switches: how often a process slept (voluntary: one per wait that blocked, so one per
//! wake-up) and how often the scheduler took its CPU away (involuntary). Read from
//! `/proc/PID/status` for the processes of a system, from `getrusage(RUSAGE_THREAD)` for the
//! benchmark's own thread (the launcher's end of the cycle). Also the CPU time the scheduler
//! counted (`schedstat`, ns: exact, not sampled at the clock tick).

use serde::Serialize;

/// Voluntary and involuntary context switches so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Switches {
    pub voluntary: u64,
    pub involuntary: u64,
}

impl std::ops::Sub for Switches {
    type Output = Switches;
    fn sub(self, before: Switches) -> Switches {
        Switches {
            voluntary: self.voluntary.saturating_sub(before.voluntary),
            involuntary: self.involuntary.saturating_sub(before.involuntary),
        }
    }
}

impl std::ops::AddAssign for Switches {
    fn add_assign(&mut self, other: Switches) {
        self.voluntary += other.voluntary;
        self.involuntary += other.involuntary;
    }
}

/// Process `pid`'s switches (all its threads), from `/proc/PID/status`; zero when it is gone.
pub fn of_process(pid: u32) -> Switches {
    let Ok(text) = std::fs::read_to_string(format!("/proc/{pid}/status")) else { return Switches::default() };
    parse_status(&text)
}

fn parse_status(text: &str) -> Switches {
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim_start_matches(':').trim().parse().ok())
            .unwrap_or(0)
    };
    Switches { voluntary: field("voluntary_ctxt_switches"), involuntary: field("nonvoluntary_ctxt_switches") }
}

/// The calling thread's switches.
pub fn of_this_thread() -> Switches {
    // SAFETY: an all-zero rusage is valid, and getrusage fills it.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage writes into our valid rusage.
    unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut r) };
    Switches { voluntary: r.ru_nvcsw.max(0) as u64, involuntary: r.ru_nivcsw.max(0) as u64 }
}

/// The switches of the cycle's processes at one moment.
#[derive(Debug, Clone, Copy, Default)]
pub struct CycleSwitches {
    pub launch: Switches,
    pub plant: Switches,
    /// All agents together.
    pub agents: Switches,
}

impl std::ops::Sub for CycleSwitches {
    type Output = CycleSwitches;
    fn sub(self, before: CycleSwitches) -> CycleSwitches {
        CycleSwitches {
            launch: self.launch - before.launch,
            plant: self.plant - before.plant,
            agents: self.agents - before.agents,
        }
    }
}

impl std::ops::AddAssign for CycleSwitches {
    fn add_assign(&mut self, other: CycleSwitches) {
        self.launch += other.launch;
        self.plant += other.plant;
        self.agents += other.agents;
    }
}

/// Context switches per cycle (or per tick), by process.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PerCycle {
    /// Voluntary switches (wake-ups) per cycle: the launcher's end, the plant, all agents, and
    /// all together.
    pub launch: f64,
    pub plant: f64,
    pub agents: f64,
    pub total: f64,
    /// Involuntary switches per cycle, all processes together.
    pub involuntary_total: f64,
}

impl PerCycle {
    pub fn of(s: &CycleSwitches, cycles: usize) -> Self {
        let n = cycles.max(1) as f64;
        let involuntary = s.launch.involuntary + s.plant.involuntary + s.agents.involuntary;
        let total = s.launch.voluntary + s.plant.voluntary + s.agents.voluntary;
        Self {
            launch: s.launch.voluntary as f64 / n,
            plant: s.plant.voluntary as f64 / n,
            agents: s.agents.voluntary as f64 / n,
            total: total as f64 / n,
            involuntary_total: involuntary as f64 / n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_lines_parse_and_this_process_has_switched() {
        let s = parse_status("Name:\tplant\nvoluntary_ctxt_switches:\t12\nnonvoluntary_ctxt_switches:\t3\n");
        assert_eq!(s, Switches { voluntary: 12, involuntary: 3 });
        assert_eq!(parse_status("Name: x\n"), Switches::default());
        std::thread::sleep(std::time::Duration::from_millis(1));
        assert!(of_process(std::process::id()).voluntary > 0);
        assert!(of_this_thread().voluntary > 0);
        let s = CycleSwitches {
            launch: Switches { voluntary: 10, involuntary: 1 },
            plant: Switches { voluntary: 20, involuntary: 0 },
            agents: Switches { voluntary: 30, involuntary: 3 },
        };
        let p = PerCycle::of(&s, 10);
        assert_eq!((p.launch, p.plant, p.agents, p.total, p.involuntary_total), (1.0, 2.0, 3.0, 6.0, 0.4));
    }
}

/// The CPU time the scheduler counted for a task, ns: the first field of a `schedstat` file.
fn schedstat_ns(path: &str) -> u64 {
    std::fs::read_to_string(path).ok().and_then(|t| t.split_whitespace().next()?.parse().ok()).unwrap_or(0)
}

/// Process `pid`'s CPU time so far, all its threads, ns; zero when it is gone.
pub fn cpu_ns_of_process(pid: u32) -> u64 {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return 0 };
    tasks.flatten().map(|t| schedstat_ns(&format!("{}/schedstat", t.path().display()))).sum()
}

/// The calling thread's CPU time so far, ns.
pub fn cpu_ns_of_this_thread() -> u64 {
    schedstat_ns("/proc/thread-self/schedstat")
}

/// The CPU time of the cycle's processes at one moment, ns.
#[derive(Debug, Clone, Copy, Default)]
pub struct CycleCpu {
    pub launch: u64,
    pub plant: u64,
    /// All agents together.
    pub agents: u64,
}

impl std::ops::Sub for CycleCpu {
    type Output = CycleCpu;
    fn sub(self, before: CycleCpu) -> CycleCpu {
        CycleCpu {
            launch: self.launch.saturating_sub(before.launch),
            plant: self.plant.saturating_sub(before.plant),
            agents: self.agents.saturating_sub(before.agents),
        }
    }
}
