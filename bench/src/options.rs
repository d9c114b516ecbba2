//! What `launch bench` is asked to measure ([`BenchOptions`]), and the other agent it runs beside
//! ours when none is named ([`default_other_agent`]).

use std::path::{Path, PathBuf};

/// What to measure.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Small counts: finishes in under 30 s (for CI: the output, not the figures, is checked).
    pub quick: bool,
    /// Where bench.json, bench.svg and the realtime run go.
    pub out: PathBuf,
    /// Seconds of the realtime run; 3 with `quick`, 60 otherwise.
    pub realtime_s: Option<f64>,
    /// The formation to cycle; the default scenario when `None`.
    pub scenario: Option<PathBuf>,
    /// Formation sizes to measure the cycle for besides the scenario's (robots on a circle with a
    /// derived minimally rigid graph).
    pub robots: Vec<usize>,
    /// `--agent ID=PROGRAM` of a second realtime run with another agent beside ours (the Python
    /// agent: `2=target/py-venv/bin/python examples/python/paper_agent.py`); `None`: no such run.
    pub other_agent: Option<String>,
}

/// The other agent's realtime row when its program is there: the Python paper agent in the
/// virtual environment `python/setup-venv.sh` makes, from the repository root.
pub fn default_other_agent() -> Option<String> {
    let (py, script) = (Path::new("target/py-venv/bin/python"), Path::new("examples/python/paper_agent.py"));
    (py.is_file() && script.is_file()).then(|| format!("2={} {}", py.display(), script.display()))
}
