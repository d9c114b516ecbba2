//! Where each process of a run ran, for `resources.json` and `summary.json`: the placement asked
//! for and each process's CPU list as the kernel reported it after its start.

use crate::children::Children;
use crate::error::LaunchError;
use crate::placement::{Placement, cpus_of};
use crate::run::ProcessUsage;
use std::collections::HashMap;
use std::path::Path;

/// The run's placement and every process's CPU list.
pub struct Placed {
    /// `{"cpus": "1" | "scheduler", "rt_priority": N | null}`.
    pub placement: serde_json::Value,
    /// CPU list by pid (the launcher's own read at the end, the children's at their start).
    cpus: HashMap<u32, String>,
    /// name, pid, CPUs of every process, in the order of `resources.json`.
    processes: Vec<serde_json::Value>,
}

impl Placed {
    pub fn new(placement: &Placement, kids: &Children, processes: &[ProcessUsage]) -> Self {
        let mut cpus = kids.cpus_of.clone();
        let me = std::process::id();
        cpus.insert(me, cpus_of(0));
        let processes = processes
            .iter()
            .map(|p| serde_json::json!({"name": p.name, "pid": p.pid, "cpus": cpus.get(&p.pid).map_or("?", |s| s.as_str())}))
            .collect();
        Self { placement: placement.describe(), cpus, processes }
    }

    /// Process `pid`'s CPU list (`0-1`), `?` if unknown.
    pub fn cpus_of(&self, pid: u32) -> &str {
        self.cpus.get(&pid).map_or("?", |s| s.as_str())
    }

    /// Adds `placement` (what was asked and where each process ran) to the run's `summary.json`.
    /// (`launch report` rebuilds the summary from `run.bin`, which does not hold it; the same
    /// account stays in `resources.json`.)
    pub fn add_to_summary(&self, dir: &Path) -> Result<(), LaunchError> {
        let path = dir.join(crate::report::SUMMARY_JSON);
        let Ok(text) = std::fs::read_to_string(&path) else { return Ok(()) };
        let Ok(mut v) = serde_json::from_str::<serde_json::Value>(&text) else { return Ok(()) };
        if let Some(obj) = v.as_object_mut() {
            let mut p = self.placement.clone();
            if let Some(po) = p.as_object_mut() {
                po.insert("processes".into(), serde_json::Value::Array(self.processes.clone()));
            }
            obj.insert("placement".into(), p);
        }
        Ok(crate::report::write_atomic(&path, format!("{v:#}\n").as_bytes())?)
    }
}
