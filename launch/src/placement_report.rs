//! Where each process of a run ran, for `resources.json` and `summary.json`: the placement asked
//! for and each process's CPU list as the kernel reported it after its start.

use crate::children::Children;
use crate::placement::{Placement, cpus_of};
use std::collections::HashMap;
use std::path::Path;

/// The run's placement and every process's CPU list.
pub struct Placed {
    /// `{"cpus": "1" | "scheduler", "rt_priority": N | null}`.
    pub placement: serde_json::Value,
    /// CPU list by pid (the launcher's own read at the end, the children's at their start).
    cpus: HashMap<u32, String>,
}

impl Placed {
    pub fn new(placement: &Placement, kids: &Children) -> Self {
        let mut cpus = kids.cpus_of.clone();
        cpus.insert(std::process::id(), cpus_of(0));
        Self { placement: placement.describe(), cpus }
    }

    /// Process `pid`'s CPU list (`0-1`), `?` if unknown.
    pub fn cpus_of(&self, pid: u32) -> &str {
        self.cpus.get(&pid).map_or("?", |s| s.as_str())
    }
}

/// Adds `placement` (what was asked and where each process ran, from the run folder's
/// `resources.json`) to its `summary.json`: the run does it when it ends, and `launch report`
/// again after rebuilding the summary from `run.bin` (which does not hold it), so that both write
/// the same bytes. A folder without `resources.json` (or one from before placements) is left alone.
pub fn add_to_summary(dir: &Path) -> Result<(), crate::report::ReportError> {
    let path = dir.join(crate::report::SUMMARY_JSON);
    let res = std::fs::read_to_string(dir.join(crate::run::RESOURCES_JSON))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    let (Some(res), Ok(text)) = (res, std::fs::read_to_string(&path)) else { return Ok(()) };
    let Some(mut placement) = res.get("placement").cloned() else { return Ok(()) };
    let processes: Vec<serde_json::Value> = res["processes"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|p| serde_json::json!({"name": p["name"], "pid": p["pid"], "cpus": p["cpus"]}))
        .collect();
    if let Some(po) = placement.as_object_mut() {
        po.insert("processes".into(), serde_json::Value::Array(processes));
    }
    // Appended as the last key, the rest of the summary left as the report wrote it.
    let (Some(end), false) = (text.rfind('}'), text.contains("\n  \"placement\": ")) else { return Ok(()) };
    let nested = format!("{placement:#}").replace('\n', "\n  ");
    let head = text[..end].trim_end();
    let out = format!("{head},\n  \"placement\": {nested}\n}}\n");
    crate::report::write_atomic(&path, out.as_bytes())
}
