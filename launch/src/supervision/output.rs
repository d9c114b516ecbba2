//! What the run's processes write: each line of a child's standard output and error is shown on
//! the launcher's terminal with its process's name in front (`agent 2: …`), kept in the run folder
//! (`logs/<process>.log`), and handed to the recording with its level, each process bounded to
//! [`LOG_CAP`] bytes: a controller that writes megabytes per second neither fills the disk nor
//! the terminal.

use crate::run_folder::recording::{LogLevel, LogRecord};
use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The most bytes of one process's lines that are kept (in its log file, in the recording and on
/// the terminal); the rest is counted and said once.
pub const LOG_CAP: u64 = 1 << 20;
/// The longest line kept, bytes; a longer one is cut there (and its rest read as further lines).
pub const MAX_LINE: usize = 4096;
/// The most lines waiting for the next frame (a process that writes faster than the ticks go).
const MAX_PENDING: usize = 4096;

/// The children's output, shared by the reader threads (one per pipe) and the launcher.
#[derive(Clone, Default)]
pub struct Output {
    shared: Arc<Mutex<Shared>>,
    threads: Arc<Mutex<Vec<JoinHandle<()>>>>,
}

#[derive(Default)]
struct Shared {
    /// `DIR/logs`, once the run folder is known; `None`: the terminal only.
    dir: Option<PathBuf>,
    /// Per process: bytes kept so far, and lines and bytes dropped beyond the cap.
    kept: HashMap<String, (u64, u64, u64)>,
    files: HashMap<String, std::fs::File>,
    pending: Vec<LogRecord>,
}

/// The level of a line from the word at its start, else from its stream.
pub fn level_of(text: &str, stderr: bool) -> LogLevel {
    let word = text.split(':').next().unwrap_or("").trim().to_ascii_lowercase();
    match word.as_str() {
        "debug" | "trace" => LogLevel::Debug,
        "info" => LogLevel::Info,
        "warning" | "warn" => LogLevel::Warning,
        "error" | "critical" | "fatal" => LogLevel::Error,
        _ if stderr => LogLevel::Warning,
        _ => LogLevel::Info,
    }
}

impl Output {
    /// Output kept in `dir/logs` (created on the first line); `None`: shown only.
    pub fn new(dir: Option<&Path>) -> Self {
        let out = Self::default();
        if let Ok(mut s) = out.shared.lock() {
            s.dir = dir.map(|d| d.join("logs"));
        }
        out
    }

    /// Reads `pipe` (process `name`'s standard output, or error with `stderr`) line by line on a
    /// thread of its own until it closes.
    pub fn attach(&self, name: String, pipe: impl Read + Send + 'static, stderr: bool) {
        let me = self.clone();
        // The termination signals blocked: sent to the launcher, they cut the tick loop's sleep.
        let builder = std::thread::Builder::new().name(format!("output {name}"));
        let reader = ipc::spawn_without_termination_signals(builder, move || {
            let mut lines = BufReader::new(pipe);
            let mut buf = Vec::with_capacity(256);
            loop {
                buf.clear();
                // At most MAX_LINE bytes per line: a line without an end cannot grow without bound.
                match (&mut lines).take(MAX_LINE as u64).read_until(b'\n', &mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(_) => me.line(&name, &String::from_utf8_lossy(&buf), stderr),
                }
            }
        });
        if let (Ok(handle), Ok(mut threads)) = (reader, self.threads.lock()) {
            threads.push(handle);
        }
    }

    fn line(&self, name: &str, raw: &str, stderr: bool) {
        let text = raw.trim_end_matches(['\n', '\r']);
        let Ok(mut s) = self.shared.lock() else { return };
        let dir = s.dir.clone();
        let kept = s.kept.entry(name.to_string()).or_default();
        let size = text.len() as u64 + 1;
        if kept.0 + size > LOG_CAP {
            if kept.1 == 0 {
                let note =
                    format!("{name}: (its output beyond {} MiB is not kept; the rest is counted)", LOG_CAP >> 20);
                let _ = writeln!(std::io::stderr(), "{note}");
            }
            kept.1 += 1;
            kept.2 += size;
            return;
        }
        kept.0 += size;
        // The process's own `agent 2: ` in front is not said twice.
        let prefix = format!("{name}: ");
        let own = text.strip_prefix(&prefix);
        let body = own.unwrap_or(text);
        let shown = if own.is_some() { text.to_string() } else { format!("{prefix}{text}") };
        if stderr {
            let _ = writeln!(std::io::stderr(), "{shown}");
        } else {
            let _ = writeln!(std::io::stdout(), "{shown}");
        }
        if let Some(dir) = dir {
            let file = file_for(&mut s.files, &dir, name);
            if let Some(f) = file {
                let _ = writeln!(f, "{body}");
            }
        }
        if s.pending.len() < MAX_PENDING {
            let level = level_of(body, stderr);
            s.pending.push(LogRecord { process: name.to_string(), level, text: body.to_string() });
        }
    }

    /// The lines since the last call, for the next frame.
    pub fn take(&self) -> Vec<LogRecord> {
        self.shared.lock().map(|mut s| std::mem::take(&mut s.pending)).unwrap_or_default()
    }

    /// Waits up to `grace` for the pipes to close (the children are gone), then notes in each
    /// log file how much was dropped beyond the cap.
    pub fn finish(&self, grace: Duration) {
        let start = Instant::now();
        let threads = self.threads.lock().map(|mut t| std::mem::take(&mut *t)).unwrap_or_default();
        for t in threads {
            while !t.is_finished() && start.elapsed() < grace {
                std::thread::sleep(Duration::from_millis(2));
            }
            if t.is_finished() {
                let _ = t.join();
            }
        }
        let Ok(mut s) = self.shared.lock() else { return };
        let Some(dir) = s.dir.clone() else { return };
        let dropped: Vec<(String, u64, u64)> =
            s.kept.iter().filter(|(_, k)| k.1 > 0).map(|(n, k)| (n.clone(), k.1, k.2)).collect();
        for (name, lines, bytes) in dropped {
            if let Some(f) = file_for(&mut s.files, &dir, &name) {
                let _ = writeln!(
                    f,
                    "[launch: {lines} more lines ({bytes} bytes) not kept: at most {LOG_CAP} bytes per process]"
                );
            }
        }
    }
}

/// `logs/<process>.log` (spaces as dashes), created new in `dir` on first use.
fn file_for<'a>(
    files: &'a mut HashMap<String, std::fs::File>,
    dir: &Path,
    name: &str,
) -> Option<&'a mut std::fs::File> {
    if !files.contains_key(name) {
        let _ = std::fs::create_dir(dir);
        let path = dir.join(format!("{}.log", name.replace(' ', "-")));
        let f = std::fs::OpenOptions::new().create(true).append(true).open(path).ok()?;
        files.insert(name.to_string(), f);
    }
    files.get_mut(name)
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_kept_up_to_the_cap_with_their_level_and_without_a_second_prefix() {
        let dir = tempfile::tempdir().unwrap();
        let out = Output::new(Some(dir.path()));
        let text = "agent 2: error: bad\nplain\ninfo: ready\n".to_string() + &"x".repeat(MAX_LINE + 10) + "\n";
        out.attach("agent 2".into(), std::io::Cursor::new(text.into_bytes()), true);
        let big = "y".repeat(1000) + "\n";
        out.attach("plant".into(), std::io::Cursor::new(big.repeat(2000).into_bytes()), false);
        out.finish(Duration::from_secs(5));
        let lines = out.take();
        let two: Vec<_> = lines.iter().filter(|l| l.process == "agent 2").collect();
        assert_eq!((two[0].text.as_str(), two[0].level), ("error: bad", LogLevel::Error));
        assert_eq!((two[1].text.as_str(), two[1].level), ("plain", LogLevel::Warning));
        assert_eq!(two[2].level, LogLevel::Info);
        assert_eq!(two[3].text.len(), MAX_LINE, "a long line is cut");
        let log = std::fs::read_to_string(dir.path().join("logs/agent-2.log")).unwrap();
        assert!(log.starts_with("error: bad\nplain\n"), "{log}");
        let plant = std::fs::read_to_string(dir.path().join("logs/plant.log")).unwrap();
        assert!(plant.len() as u64 <= LOG_CAP + 200, "{} bytes", plant.len());
        assert!(plant.ends_with("not kept: at most 1048576 bytes per process]\n"), "{}", &plant[plant.len() - 120..]);
    }
}
