//! Load beside a realtime run, as cyclictest is run beside stress-ng: one busy loop per CPU, and
//! in the `cpu+mem+io` variant also a thread that streams through 64 MiB of memory and one that
//! writes and syncs a file, each ended when the run is over.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// What runs beside the realtime run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadKind {
    /// One busy loop per CPU.
    Cpu,
    /// The busy loops, a memory streamer and a file writer that syncs every MiB.
    CpuMemIo,
}

impl LoadKind {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Cpu => "cpu",
            Self::CpuMemIo => "cpu+mem+io",
        }
    }
}

/// Bytes the memory streamer writes through, again and again.
const STREAM_BYTES: usize = 64 << 20;
/// Bytes the file writer writes (and syncs) at a time; the file is cut back at 64 MiB.
const WRITE_BYTES: usize = 1 << 20;

/// The running load; [`Load::stop`] (or drop) ends it and removes its file.
pub struct Load {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
    file: Option<PathBuf>,
}

impl Load {
    /// Starts `kind` with one busy loop per CPU this process may run on; the writer's file goes in
    /// `dir`.
    pub fn start(kind: LoadKind, dir: &Path) -> std::io::Result<Self> {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        let stop = Arc::new(AtomicBool::new(false));
        let mut load = Self { stop: stop.clone(), threads: Vec::new(), file: None };
        for i in 0..cpus {
            let stop = stop.clone();
            load.threads.push(std::thread::Builder::new().name(format!("busy-{i}")).spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    std::hint::spin_loop();
                }
            })?);
        }
        if kind == LoadKind::CpuMemIo {
            let s = stop.clone();
            load.threads.push(std::thread::Builder::new().name("memory".into()).spawn(move || stream(&s))?);
            let path = dir.join("load-io.tmp");
            let file = std::fs::File::create(&path)?;
            load.file = Some(path);
            let s = stop.clone();
            load.threads.push(std::thread::Builder::new().name("io".into()).spawn(move || write(file, &s))?);
        }
        Ok(load)
    }

    /// Ends the load and waits for its threads.
    pub fn stop(mut self) {
        self.end();
    }

    fn end(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        if let Some(f) = self.file.take() {
            let _ = std::fs::remove_file(f);
        }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.end();
    }
}

fn stream(stop: &AtomicBool) {
    let mut buf = vec![0u8; STREAM_BYTES];
    let mut round = 0u8;
    while !stop.load(Ordering::Relaxed) {
        round = round.wrapping_add(1);
        for chunk in buf.chunks_mut(4096) {
            chunk[0] = round;
            if stop.load(Ordering::Relaxed) {
                return;
            }
        }
        std::hint::black_box(&buf);
    }
}

fn write(mut file: std::fs::File, stop: &AtomicBool) {
    let block = vec![0x5au8; WRITE_BYTES];
    let mut written = 0usize;
    while !stop.load(Ordering::Relaxed) {
        if file.write_all(&block).and_then(|_| file.sync_data()).is_err() {
            return;
        }
        written += WRITE_BYTES;
        if written >= STREAM_BYTES {
            written = 0;
            if file.set_len(0).is_err() || std::io::Seek::rewind(&mut file).is_err() {
                return;
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn the_load_ends_and_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let load = Load::start(LoadKind::CpuMemIo, dir.path()).unwrap();
        assert!(dir.path().join("load-io.tmp").exists());
        std::thread::sleep(std::time::Duration::from_millis(50));
        load.stop();
        assert!(!dir.path().join("load-io.tmp").exists());
    }
}
