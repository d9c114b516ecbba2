//! The files of a run folder made from `run.bin`, read as a stream (never all frames at once), in
//! the order of their worth: `summary.json` first (one pass over the frames), then the CSVs (a
//! second pass, which also gathers the figures' bounded series), then `run.mcap` for Foxglove (a
//! third pass), the figures last. A file that
//! cannot be written is reported and the next one is tried, so that on a full disk what fits of
//! the most valuable is kept; `launch report DIR` later makes the rest.

use crate::run_folder::atomic::{self, AtomicFile, WriteError};
use crate::run_folder::cancel;
use crate::run_folder::figures::PlotError;
use crate::run_folder::recording::{Header, RecordError, RecordReader};
use crate::run_folder::series::FigureSeries;
use crate::run_folder::tables::{self, EDGES_CSV, ERRORS_CSV, POSES_CSV, RUN_BIN, SUMMARY_JSON, Summary, Tally};
use std::path::{Path, PathBuf};

/// Why a report, or one file of it, could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error("{}: the recording holds no frame", path.display())]
    Empty { path: PathBuf },
    #[error(transparent)]
    Figure(#[from] PlotError),
    #[error("cannot encode {what}: {source}")]
    Json {
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
    #[error(transparent)]
    Mcap(#[from] crate::viz::mcap::McapError),
    #[error(transparent)]
    Folder(#[from] crate::run_folder::folder::FolderError),
    /// A termination request stopped the writing ([`crate::run_folder::cancel`]).
    #[error("{what} not written: interrupted (`launch report` on the run folder writes it)")]
    Interrupted { what: &'static str },
}

impl ReportError {
    /// Whether a termination request, not a failure, left the file unwritten.
    pub fn is_interrupted(&self) -> bool {
        matches!(
            self,
            ReportError::Interrupted { .. } | ReportError::Mcap(crate::viz::mcap::McapError::Interrupted { .. })
        )
    }
}

/// `summary.json`'s text.
pub fn summary_json(s: &Summary) -> Result<String, ReportError> {
    Ok(serde_json::to_string_pretty(s).map_err(|source| ReportError::Json { what: SUMMARY_JSON, source })? + "\n")
}

/// [`crate::run_folder::atomic::write_atomic`] for the code that writes through the report.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    Ok(atomic::write_atomic(path, bytes)?)
}


/// What [`write_outputs`] made.
#[derive(Debug)]
pub struct Outputs {
    pub summary: Summary,
    /// Frames in `run.bin`.
    pub frames: u64,
    /// `run.bin` ends inside a frame (a killed launcher); the frames before it were used.
    pub truncated: bool,
    /// The files that could not be written, each with why, in the order they were tried.
    pub unwritten: Vec<ReportError>,
}

/// [`ReportError::Interrupted`] for `what` if the writing should stop ([`cancel`]).
fn check_cancel(what: &'static str) -> Result<(), ReportError> {
    if cancel::stop_requested() { Err(ReportError::Interrupted { what }) } else { Ok(()) }
}

/// The summary of `dir/run.bin`, read frame by frame.
fn tally(bin: &Path) -> Result<(Header, Tally, bool), ReportError> {
    let mut reader = RecordReader::open(bin)?;
    let mut tally = Tally::new(reader.header());
    while let Some(f) = reader.next_frame()? {
        check_cancel(SUMMARY_JSON)?;
        tally.push(&f);
    }
    Ok((reader.header().clone(), tally, reader.truncated()))
}

/// Writes `summary.json`, then runs `after_summary` (the run's `resources.json`), then the CSVs,
/// (with `mcap`) `run.mcap` and (with `plots`) the figures, all from `dir/run.bin`. Fails only
/// when `run.bin` cannot be read; with no frame in it (a run that never started: a process did
/// not connect), only the summary (0 ticks, not complete) and what `after_summary` writes.
pub fn write_outputs(
    dir: &Path,
    plots: bool,
    mcap: bool,
    placement: Option<&serde_json::Value>,
    after_summary: impl FnOnce() -> Result<(), ReportError>,
) -> Result<Outputs, ReportError> {
    let bin = dir.join(RUN_BIN);
    let (header, tally, truncated) = match tally(&bin) {
        // Interrupted before the summary: nothing else is written either.
        Err(e) if e.is_interrupted() => return Err(e),
        other => other?,
    };
    let summary = tally.finish(&header);
    let mut out = Outputs { summary, frames: tally.frames(), truncated, unwritten: Vec::new() };
    let mut json = None;
    {
        let written = summary_json(&out.summary).and_then(|text| {
            let text = crate::run_folder::resources::with_placement(text, placement);
            write_atomic(&dir.join(SUMMARY_JSON), text.as_bytes())?;
            Ok(text)
        });
        match written {
            Ok(text) => json = Some(text),
            Err(e) => out.unwritten.push(e),
        }
    }
    out.unwritten.extend(after_summary().err());
    if out.frames > 0 && cancel::stop_requested() {
        out.unwritten.push(ReportError::Interrupted { what: "the CSVs, run.mcap and the figures" });
        return Ok(out);
    }
    if out.frames > 0 {
        let (failed, series) = write_csvs(dir, &bin, &header, out.frames, plots);
        out.unwritten.extend(failed);
        if mcap {
            // The summary's text as the run would have written it, even when summary.json was not.
            let text = json.map_or_else(
                || {
                    summary_json(&out.summary)
                        .map(|t| crate::run_folder::resources::with_placement(t, placement))
                },
                Ok,
            );
            let mcap_path = dir.join(crate::viz::mcap::RUN_MCAP);
            let written =
                text.and_then(|t| Ok(crate::viz::mcap::write_mcap(&mcap_path, &bin, truncated, &out.summary, &t)?));
            out.unwritten.extend(written.err());
        }
        if let Some(s) = series {
            match check_cancel("the figures") {
                Ok(()) => out.unwritten.extend(
                    crate::run_folder::figures::write_plots(dir, &s.finish()).into_iter().map(ReportError::from),
                ),
                Err(e) => out.unwritten.push(e),
            }
        }
    }
    Ok(out)
}

/// The CSVs; returns what could not be written and (with `plots`, when `run.bin` could be read
/// again) the figures' series.
fn write_csvs(
    dir: &Path,
    bin: &Path,
    header: &Header,
    frames: u64,
    plots: bool,
) -> (Vec<ReportError>, Option<FigureSeries>) {
    let mut failed = Vec::new();
    let open = |name: &str| AtomicFile::create(&dir.join(name)).map_err(ReportError::from);
    let (mut poses, mut errors) = (open(POSES_CSV), open(ERRORS_CSV));
    let mut series = plots.then(|| FigureSeries::new(header, frames));
    let mut rows = String::new();
    let write = |file: &mut Result<AtomicFile, ReportError>, text: &str| {
        if let Ok(f) = file {
            f.write_all(text.as_bytes());
        }
    };
    write(&mut poses, tables::POSES_HEADER);
    write(&mut errors, tables::ERRORS_HEADER);
    let read = RecordReader::open(bin).map_err(ReportError::from).and_then(|mut reader| {
        while let Some(f) = reader.next_frame()? {
            check_cancel("poses.csv and errors.csv")?;
            rows.clear();
            tables::poses_rows(&f, &mut rows);
            write(&mut poses, &rows);
            rows.clear();
            tables::errors_rows(&f, &mut rows);
            write(&mut errors, &rows);
            if let Some(s) = &mut series {
                s.push(&f);
            }
        }
        Ok(())
    });
    // A read error now (the file changed under us) leaves the CSVs unwritten rather than short.
    if let Err(e) = read {
        failed.push(e);
        return (failed, None);
    }
    for file in [poses, errors] {
        failed.extend(file.and_then(|f| Ok(f.commit()?)).err());
    }
    let edges = tables::edges_csv(&header.scenario);
    failed.extend(atomic::write_atomic(&dir.join(EDGES_CSV), edges.as_bytes()).err().map(ReportError::from));
    (failed, series)
}

/// `launch report DIR`: rebuilds the CSVs, the summary, (with `mcap`) `run.mcap` and (with
/// `plots`) the figures from
/// `DIR/run.bin` alone. Fails when `run.bin` cannot be read or holds no frame; the files that
/// could not be written are in [`Outputs::unwritten`].
pub fn rebuild(dir: &Path, plots: bool, mcap: bool) -> Result<Outputs, ReportError> {
    // One writer at a time; what a killed earlier report or run left half-written goes first.
    let _folder = crate::run_folder::folder::lock(dir)?;
    crate::run_folder::folder::remove_stale_temporaries(dir)?;
    // Where each process ran is not in run.bin: taken from resources.json, as the run had it.
    let placement = crate::run_folder::resources::placement_of_folder(dir);
    let out = write_outputs(dir, plots, mcap, placement.as_ref(), || Ok(()))?;
    if out.frames == 0 {
        return Err(ReportError::Empty { path: dir.join(RUN_BIN) });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_folder::recording::{EdgeRecord, FrameRecord, RecordWriter, TickTiming, read_recording};

    fn write_run(dir: &Path, frames: u64) {
        let header = crate::run_folder::recording::test_header();
        let mut w = RecordWriter::create(&dir.join(RUN_BIN), &header).unwrap();
        for k in 0..frames {
            let e = 1.0 / (1.0 + k as f64);
            w.append(&FrameRecord {
                tick: k,
                time_s: k as f64 * 0.05,
                robots: Vec::new(),
                edges: vec![EdgeRecord { i: 1, j: 2, distance_m: 1.0 + e, error_m: e }],
                timing: TickTiming::default(),
                events: Vec::new(),
                logs: Vec::new(),
            })
            .unwrap();
        }
    }

    #[test]
    fn the_summary_is_written_before_anything_else_and_matches_the_recording() {
        let dir = tempfile::tempdir().unwrap();
        write_run(dir.path(), 50);
        let before = |name: &str| dir.path().join(name).exists();
        let mut seen = None;
        let out = write_outputs(dir.path(), false, false, None, || {
            seen = Some((before(SUMMARY_JSON), before(POSES_CSV), before(ERRORS_CSV)));
            Ok(())
        })
        .unwrap();
        assert_eq!(seen, Some((true, false, false)), "summary.json first, the CSVs after");
        assert!(out.unwritten.is_empty() && !out.truncated && out.frames == 50);
        let rec = read_recording(&dir.path().join(RUN_BIN)).unwrap();
        assert_eq!(out.summary, tables::summarize(&rec));
        let text = std::fs::read_to_string(dir.path().join(ERRORS_CSV)).unwrap();
        assert_eq!(text.lines().count(), 51);
        assert!(text.starts_with(tables::ERRORS_HEADER));
    }

    #[test]
    fn a_recording_without_frames_writes_only_its_summary_and_report_refuses_it() {
        let dir = tempfile::tempdir().unwrap();
        write_run(dir.path(), 0);
        let out = write_outputs(dir.path(), true, true, None, || Ok(())).unwrap();
        assert_eq!((out.frames, out.summary.ticks, out.summary.complete), (0, 0, false));
        let mut names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        names.sort();
        assert_eq!(names, [RUN_BIN, SUMMARY_JSON]);
        assert!(matches!(rebuild(dir.path(), true, true), Err(ReportError::Empty { .. })));
    }
}
