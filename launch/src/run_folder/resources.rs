//! Where each process of a run ran, for `resources.json` and `summary.json`: the placement asked
//! for and each process's CPU list as the kernel reported it after its start.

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
    /// `placement` as `Placement::describe` gives it; `cpus` each process's CPU list by pid.
    pub fn new(placement: serde_json::Value, cpus: HashMap<u32, String>) -> Self {
        Self { placement, cpus }
    }

    /// Process `pid`'s CPU list (`0-1`), `?` if unknown.
    pub fn cpus_of(&self, pid: u32) -> &str {
        self.cpus.get(&pid).map_or("?", |s| s.as_str())
    }
}

/// The `placement` entry of `summary.json` (what was asked and where each process ran) from the
/// run's `resources.json` value; `None` for a folder from before placements.
pub fn summary_placement(resources: &serde_json::Value) -> Option<serde_json::Value> {
    let mut placement = resources.get("placement").cloned()?;
    let processes: Vec<serde_json::Value> = resources["processes"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|p| serde_json::json!({"name": p["name"], "pid": p["pid"], "cpus": p["cpus"]}))
        .collect();
    if let Some(po) = placement.as_object_mut() {
        po.insert("processes".into(), serde_json::Value::Array(processes));
    }
    Some(placement)
}

/// [`summary_placement`] from a run folder's `resources.json` (`launch report`, which rebuilds
/// `summary.json` from `run.bin`, which does not hold it).
pub fn placement_of_folder(dir: &Path) -> Option<serde_json::Value> {
    use std::io::Read;
    // The folder's own file (never through a link), and no more of it than a run writes.
    let file = crate::run_folder::atomic::open_no_follow(&dir.join(crate::run_folder::names::RESOURCES_JSON)).ok()?;
    let mut text = String::new();
    file.take(MAX_RESOURCES_BYTES).read_to_string(&mut text).ok()?;
    summary_placement(&serde_json::from_str(&text).ok()?)
}

/// The most of `resources.json` `launch report` reads (a run's is about a KiB per process).
const MAX_RESOURCES_BYTES: u64 = 1 << 20;

/// The summary's JSON text with `placement` appended as its last key (unchanged without one).
pub fn with_placement(text: String, placement: Option<&serde_json::Value>) -> String {
    let Some(placement) = placement else { return text };
    let Some(end) = text.rfind('}') else { return text };
    let nested = format!("{placement:#}").replace('\n', "\n  ");
    let head = text[..end].trim_end();
    format!("{head},\n  \"placement\": {nested}\n}}\n")
}
