//! A controller's log lines through the `log` facade: `log::info!("…")` in a controller run by
//! [`crate::main`] writes `info: …` to standard error, which the launcher shows as `agent 2: info:
//! …`, keeps in the run folder's `logs/agent-2.log` and records in `run.mcap`'s `/log` with the
//! level.
//!
//! ```
//! agents::logging::init(log::LevelFilter::Info);
//! log::info!("gain {}", 0.15); // stderr: `info: gain 0.15`
//! ```

use std::io::Write;

struct Stderr;

impl log::Log for Stderr {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &log::Record) {
        if self.enabled(record.metadata()) {
            let level = match record.level() {
                log::Level::Error => "error",
                log::Level::Warn => "warning",
                log::Level::Info => "info",
                log::Level::Debug | log::Level::Trace => "debug",
            };
            let _ = writeln!(std::io::stderr(), "{level}: {}", record.args());
        }
    }

    fn flush(&self) {}
}

/// Sends the `log` facade's records at `max` or above to standard error, one line each with its
/// level first. Once per process; a second call (or a logger of the program's own) is left alone.
pub fn init(max: log::LevelFilter) {
    static LOGGER: Stderr = Stderr;
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(max);
    }
}
