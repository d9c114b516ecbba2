//! Where the run's processes execute: the CPU affinity of the launcher and of every child
//! (`sched_setaffinity`, `--cpus LIST|auto` or the scenario's `cpus`), and optionally SCHED_FIFO
//! (`--rt-priority N`).
//!
//! **The `auto` rule: every process on one CPU, the highest-numbered one the launcher may use.**
//! The cycle is sequential (launcher → plant → agents → plant → launcher): one process works while
//! the others wait, so a second core adds nothing but cross-core wake-ups, and on the 2-vCPU VM
//! this was built on a wake-up of a process on the other, idle vCPU costs far more than a switch on
//! the same one. Measured there (`launch bench --quick`, 3 robots, one run each): iceoryx2 cycle
//! p50 127 µs / 7,400 cycles/s spread by the scheduler against 48 µs / 19,400 cycles/s all on
//! CPU 1 (2.6× faster); a 20,001-tick lockstep run 2.8–3.0 s against 1.1–1.4 s. CPU 0 is avoided
//! because it takes most device interrupts. `launch bench` measures both placements
//! (`placements.one_core`, `placements.spread` in bench.json) so the rule can be checked on
//! another machine.

use scenario::cpus::{Cpus, format_list};

/// A resolved CPU set: which CPUs, and the kernel's mask of them.
#[derive(Clone, Copy)]
pub struct Affinity {
    set: libc::cpu_set_t,
}

impl std::fmt::Debug for Affinity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Affinity({})", format_list(&self.cpus()))
    }
}

impl PartialEq for Affinity {
    fn eq(&self, other: &Self) -> bool {
        self.cpus() == other.cpus()
    }
}

impl Affinity {
    /// The set of `cpus` (each below `CPU_SETSIZE`, as [`scenario::cpus`] checks).
    pub fn of(cpus: &[u32]) -> Self {
        // SAFETY: an all-zero cpu_set_t is the empty set; CPU_SET stays inside it for numbers
        // below CPU_SETSIZE (1024), which the callers guarantee.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        for &c in cpus.iter().filter(|&&c| c <= scenario::cpus::MAX_CPU) {
            // SAFETY: c is at most MAX_CPU, below CPU_SETSIZE: CPU_SET stays inside the set.
            unsafe { libc::CPU_SET(c as usize, &mut set) };
        }
        Self { set }
    }

    /// The CPUs of the set, ascending.
    pub fn cpus(&self) -> Vec<u32> {
        // SAFETY: CPU_ISSET reads inside the set for numbers below CPU_SETSIZE.
        (0..=scenario::cpus::MAX_CPU).filter(|&c| unsafe { libc::CPU_ISSET(c as usize, &self.set) }).collect()
    }

    /// Restricts the calling thread (the process, when it is single-threaded, and every child it
    /// starts after) to the set. Async-signal-safe: one system call, so a child may call it
    /// between fork and exec.
    pub fn apply_to_self(&self) -> std::io::Result<()> {
        self.apply_to(0)
    }

    /// Restricts process `pid` (0: the caller) to the set.
    pub fn apply_to(&self, pid: u32) -> std::io::Result<()> {
        // SAFETY: a valid cpu_set_t of its own size.
        if unsafe { libc::sched_setaffinity(pid as libc::pid_t, std::mem::size_of::<libc::cpu_set_t>(), &self.set) }
            != 0
        {
            return Err(std::io::Error::last_os_error());
        }
        Ok(())
    }

    /// The affinity of process `pid` (0: the caller) now.
    pub fn of_process(pid: u32) -> std::io::Result<Self> {
        // SAFETY: the kernel fills the zeroed set.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        // SAFETY: sched_getaffinity writes at most size_of::<cpu_set_t>() bytes into our set.
        if unsafe { libc::sched_getaffinity(pid as libc::pid_t, std::mem::size_of::<libc::cpu_set_t>(), &mut set) } != 0
        {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Self { set })
    }
}

/// The CPUs this process may run on now (all of the machine's, unless a `taskset` or cgroup
/// narrowed them).
pub fn allowed_cpus() -> Vec<u32> {
    Affinity::of_process(0).map(|a| a.cpus()).unwrap_or_default()
}

/// Where the processes of a run go, resolved against this machine.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Placement {
    /// `None`: leave it to the scheduler (every process inherits the launcher's affinity).
    pub affinity: Option<Affinity>,
    /// SCHED_FIFO priority for every process, 1–99.
    pub rt_priority: Option<u32>,
}

/// The CPUs `auto` picks from `allowed`: the highest-numbered one (see the module's rule).
pub fn auto_cpus(allowed: &[u32]) -> Vec<u32> {
    allowed.last().map(|&c| vec![c]).unwrap_or_default()
}

/// Why a placement cannot be had.
#[derive(Debug, thiserror::Error)]
pub enum PlacementError {
    /// `--cpus`, `cpus =` or `--rt-priority` names what this machine does not allow (bad input).
    #[error("`{field} {value}`: {why}")]
    Bad { field: String, value: String, why: String },
    #[error("cannot place the launcher on CPUs {cpus}: {source}")]
    Affinity {
        cpus: String,
        #[source]
        source: std::io::Error,
    },
}

impl PlacementError {
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Self::Bad { .. })
    }
}

impl Placement {
    /// Resolves `request` (named `field` in errors: `--cpus` or `cpus`) against the CPUs this
    /// process may use. A CPU outside them is bad input naming the value.
    pub fn resolve(request: Option<&Cpus>, field: &str, rt_priority: Option<u32>) -> Result<Self, PlacementError> {
        if let Some(p) = rt_priority
            && !(1..=99).contains(&p)
        {
            return Err(PlacementError::Bad {
                field: "--rt-priority".into(),
                value: p.to_string(),
                why: "SCHED_FIFO priorities are 1 to 99".into(),
            });
        }
        let allowed = allowed_cpus();
        let affinity = match request {
            None => None,
            Some(Cpus::Auto) => Some(Affinity::of(&auto_cpus(&allowed))),
            Some(Cpus::List(list)) => {
                if let Some(c) = list.iter().find(|c| !allowed.contains(c)) {
                    return Err(PlacementError::Bad {
                        field: field.into(),
                        value: format_list(list),
                        why: format!(
                            "CPU {c} is not one this machine lets the launcher use ({})",
                            format_list(&allowed)
                        ),
                    });
                }
                Some(Affinity::of(list))
            }
        };
        Ok(Self { affinity, rt_priority })
    }

    /// Applies the placement to the launcher itself. SCHED_FIFO that is not permitted is
    /// reported on stderr and left out (the run goes on with the normal scheduler); the
    /// placement actually in force comes back.
    pub fn apply_to_self(&self) -> Result<Self, PlacementError> {
        if let Some(a) = &self.affinity {
            a.apply_to_self().map_err(|source| PlacementError::Affinity { cpus: format_list(&a.cpus()), source })?;
        }
        let mut applied = *self;
        if let Some(p) = self.rt_priority
            && let Err(e) = set_fifo(0, p)
        {
            eprintln!(
                "launch: --rt-priority {p}: SCHED_FIFO is not permitted here ({e}); it needs CAP_SYS_NICE or an RLIMIT_RTPRIO of at least {p} (`ulimit -r`). Running with the normal scheduler."
            );
            applied.rt_priority = None;
        }
        Ok(applied)
    }

    /// What a child gets between fork and exec.
    pub fn for_children(&self) -> ChildPlacement {
        ChildPlacement { affinity: self.affinity, rt_priority: self.rt_priority }
    }

    /// `summary.json`'s and `resources.json`'s account of it.
    pub fn describe(&self) -> serde_json::Value {
        serde_json::json!({
            "cpus": self.affinity.map_or_else(|| "scheduler".to_string(), |a| format_list(&a.cpus())),
            "rt_priority": self.rt_priority,
        })
    }
}

/// Puts the calling thread back on the normal scheduler (SCHED_OTHER), where it was under
/// SCHED_FIFO; threads it starts after inherit that. Cannot fail for a thread lowering itself.
pub fn leave_fifo() {
    // SAFETY: sched_getscheduler and sched_setscheduler on the caller (0), with a valid param.
    unsafe {
        if libc::sched_getscheduler(0) == libc::SCHED_FIFO {
            let param = libc::sched_param { sched_priority: 0 };
            let _ = libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
        }
    }
}

/// Sets SCHED_FIFO at `priority` for process `pid` (0: the caller). Async-signal-safe.
pub fn set_fifo(pid: u32, priority: u32) -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: priority as libc::c_int };
    // SAFETY: a valid sched_param.
    if unsafe { libc::sched_setscheduler(pid as libc::pid_t, libc::SCHED_FIFO, &param) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// The placement a child takes on between fork and exec (plain data: nothing to allocate there).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChildPlacement {
    pub affinity: Option<Affinity>,
    pub rt_priority: Option<u32>,
}

impl ChildPlacement {
    /// In the child, between fork and exec: only system calls.
    pub fn apply_in_child(&self) -> std::io::Result<()> {
        if let Some(a) = &self.affinity {
            a.apply_to_self()?;
        }
        if let Some(p) = self.rt_priority {
            // Refused only where the launcher's own was refused too, and then it was dropped.
            let _ = set_fifo(0, p);
        }
        Ok(())
    }
}

/// Process `pid`'s CPU list as text (`0-1`), or `?` when it cannot be read.
pub fn cpus_of(pid: u32) -> String {
    Affinity::of_process(pid).map_or_else(|_| "?".into(), |a| format_list(&a.cpus()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_round_trip_and_auto_is_the_last_cpu() {
        assert_eq!(Affinity::of(&[0, 3, 5]).cpus(), [0, 3, 5]);
        assert_eq!(auto_cpus(&[0, 1]), [1]);
        assert!(auto_cpus(&[]).is_empty());
        assert!(!allowed_cpus().is_empty());
    }

    #[test]
    fn cpus_outside_the_machine_are_refused_naming_the_value() {
        let e = Placement::resolve(Some(&Cpus::List(vec![0, 1000])), "--cpus", None).unwrap_err();
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("`--cpus 0,1000`") && e.to_string().contains("CPU 1000"), "{e}");
        let e = Placement::resolve(None, "--cpus", Some(0)).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("`--rt-priority 0`"), "{e}");
        let p = Placement::resolve(Some(&Cpus::Auto), "cpus", None).unwrap();
        assert_eq!(p.affinity.map(|a| a.cpus()), Some(auto_cpus(&allowed_cpus())));
    }
}
