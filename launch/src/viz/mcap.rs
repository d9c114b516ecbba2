//! `run.mcap`: the recording for Foxglove, written from `run.bin` read frame by frame (never all
//! frames at once; so `launch report` writes it again alike), through a temporary file and a rename. Metadata records
//! `scenario` (the scenario as TOML), `summary` (summary.json) and `run` (the header's facts).
//! Written after the run, it knows the summary ahead: `/log` has the run's start at tick 0, the
//! settled line at the tick it settled (or "did not settle" at the end) and the end line.

use super::{Channels, Encoder};
use crate::run_folder::recording::{RecordError, RecordReader};
use crate::run_folder::summary::Summary;
use foxglove::{Context, FoxgloveError, McapCompression, McapWriteOptions};
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::Path;

pub use crate::run_folder::names::RUN_MCAP;

/// Why `run.mcap` could not be written.
#[derive(Debug, thiserror::Error)]
pub enum McapError {
    #[error("{path}: {}", crate::run_folder::atomic::words(source))]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {}", foxglove_words(source))]
    Foxglove {
        path: String,
        #[source]
        source: FoxgloveError,
    },
    #[error("{path}: cannot write the scenario as TOML: {source}")]
    Toml {
        path: String,
        #[source]
        source: toml::ser::Error,
    },
    /// `run.bin` could not be read while writing `run.mcap`.
    #[error("{path}: not written: {source}")]
    Record {
        path: String,
        #[source]
        source: RecordError,
    },
    /// A termination request stopped the writing ([`crate::run_folder::cancel`]).
    #[error("{path}: not written: interrupted (`launch report` on the run folder writes it)")]
    Interrupted { path: String },
}

/// A Foxglove error in words: an I/O error under it (a full disk) as [`crate::run_folder::atomic::words`] says
/// it, anything else as the SDK says it.
fn foxglove_words(e: &FoxgloveError) -> String {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cause {
        if let Some(io) = c.downcast_ref::<std::io::Error>() {
            return crate::run_folder::atomic::words(io);
        }
        cause = c.source();
    }
    format!("cannot write the MCAP file: {e}")
}

/// Writes the recording `bin` (`run.bin`) as an MCAP file at `path`, reading one frame at a time;
/// `summary` is its summary and `summary_json` the text of `summary.json`, `truncated` whether
/// `bin` ends inside a frame.
pub fn write_mcap(
    path: &Path,
    bin: &Path,
    truncated: bool,
    summary: &Summary,
    summary_json: &str,
) -> Result<(), McapError> {
    let p = path.display().to_string();
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let written = write_to(&tmp, &p, bin, truncated, summary, summary_json)
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|source| McapError::Io { path: p.clone(), source }));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

fn write_to(
    tmp: &Path,
    p: &str,
    bin: &Path,
    truncated: bool,
    summary: &Summary,
    summary_json: &str,
) -> Result<(), McapError> {
    let io = |source| McapError::Io { path: p.to_string(), source };
    let fox = |source| McapError::Foxglove { path: p.to_string(), source };
    let record = |source| McapError::Record { path: p.to_string(), source };
    let mut reader = RecordReader::open(bin).map_err(record)?;
    let file = crate::run_folder::atomic::create_new_file(tmp).map_err(io)?;
    // A context of its own: nothing else logs into this file, and it logs nowhere else.
    let ctx = Context::new();
    let writer = ctx
        .mcap_writer_with_options(McapWriteOptions::new().compression(Some(McapCompression::Lz4)))
        .create(BufWriter::new(file))
        .map_err(fox)?;
    let h = reader.header().clone();
    // Tick 0's log time, from the first frame (the wall clock when it was sent, for `wall`).
    let first = RecordReader::open(bin).and_then(|mut r| r.next_frame()).map_err(record)?;
    let origin_ns = first.map_or(0, |f| h.log_time.origin_for(&f, h.scenario.rate_hz));
    let toml = toml::to_string(&h.scenario).map_err(|source| McapError::Toml { path: p.to_string(), source })?;
    writer.write_metadata("scenario", BTreeMap::from([("toml".to_string(), toml)])).map_err(fox)?;
    writer.write_metadata("summary", BTreeMap::from([("json".to_string(), summary_json.to_string())])).map_err(fox)?;
    let run = BTreeMap::from([
        ("program".to_string(), format!("{} {}", h.program, h.program_version)),
        ("mode".to_string(), h.mode.as_str().to_string()),
        ("duration_s".to_string(), h.duration_s.to_string()),
        ("domain".to_string(), h.domain.clone()),
        ("started_at".to_string(), h.started_at.clone()),
        ("truncated".to_string(), truncated.to_string()),
        ("log_time".to_string(), h.log_time.as_str().to_string()),
        ("log_time_origin_ns".to_string(), origin_ns.to_string()),
    ]);
    writer.write_metadata("run", run).map_err(fox)?;
    let channels = Channels::new(&ctx).map_err(fox)?;
    let mut encoder = Encoder::new(&h).with_summary_ahead(summary);
    let mut messages = Vec::new();
    while let Some(f) = reader.next_frame().map_err(record)? {
        if crate::run_folder::cancel::stop_requested() {
            return Err(McapError::Interrupted { path: p.to_string() });
        }
        encoder.frame(&f, &mut messages);
        messages.drain(..).for_each(|m| channels.log(&m));
    }
    encoder.end(summary).iter().for_each(|m| channels.log(m));
    writer.close().map_err(fox)?.flush().map_err(io)
}
