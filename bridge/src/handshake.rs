//! What Zenoh says about handshakes, which its API does not return: a tracing subscriber that
//! keeps only the few events of Zenoh's link establishment (nothing else is formatted or printed)
//! and counts them. The serving bridge logs failed handshakes from these counts, rate-limited;
//! the joining bridge tells a refused key (the run's host closed the handshake at our proof of the
//! key) from a handshake that was never completed (the link closed without a word, or no answer).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tracing::Level;
use tracing::field::{Field, Visit};
use tracing::span;

/// How often the serving bridge at most reports failed handshakes.
pub const REPORT_EVERY: Duration = Duration::from_secs(10);

const ACCEPT: &str = "zenoh_transport::unicast::establishment::accept";
const OPEN: &str = "zenoh_transport::unicast::establishment::open";
const MANAGER: &str = "zenoh_transport::unicast::manager";

/// Handshakes that failed, by why (counted since the process started).
#[derive(Debug, Default)]
pub struct Counts {
    /// Incoming: a wrong password or an unknown user.
    pub wrong_key: AtomicU64,
    /// Incoming: not completed within the accept timeout (idle or slow).
    pub timed_out: AtomicU64,
    /// Incoming: closed at once because too many handshakes were pending.
    pub turned_away: AtomicU64,
    /// Incoming: failed otherwise (malformed, closed by the other side).
    pub other: AtomicU64,
    /// Incoming: refused because the run's host had as many sessions as it takes (Zenoh's
    /// `max_sessions`); on the wire this is the close of a wrong key.
    pub full: AtomicU64,
    /// Outgoing: the other side closed our handshake with a reason (our key was refused).
    pub refused_ours: AtomicU64,
}

impl Counts {
    fn incoming(&self) -> [u64; 5] {
        [&self.wrong_key, &self.timed_out, &self.turned_away, &self.other, &self.full]
            .map(|c| c.load(Ordering::Relaxed))
    }
}

struct Capture {
    counts: &'static Counts,
}

#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0 = value.to_string();
        }
    }
}

/// The events counted (nothing else is formatted): the accepting side's failures (debug and
/// above), the opening side's errors, and the manager's lines on links it drops.
fn wanted(meta: &tracing::Metadata<'_>) -> bool {
    let (target, level) = (meta.target(), *meta.level());
    meta.is_event()
        && ((target.starts_with(ACCEPT) && level <= Level::DEBUG)
            || (target.starts_with(OPEN) && level == Level::ERROR)
            || target.starts_with(MANAGER))
}

impl tracing::Subscriber for Capture {
    fn register_callsite(&self, meta: &'static tracing::Metadata<'static>) -> tracing::subscriber::Interest {
        if wanted(meta) { tracing::subscriber::Interest::always() } else { tracing::subscriber::Interest::never() }
    }
    fn enabled(&self, meta: &tracing::Metadata<'_>) -> bool {
        wanted(meta)
    }
    fn max_level_hint(&self) -> Option<tracing::level_filters::LevelFilter> {
        Some(tracing::level_filters::LevelFilter::TRACE)
    }
    fn new_span(&self, _: &span::Attributes<'_>) -> span::Id {
        span::Id::from_u64(1)
    }
    fn record(&self, _: &span::Id, _: &span::Record<'_>) {}
    fn record_follows_from(&self, _: &span::Id, _: &span::Id) {}
    fn event(&self, event: &tracing::Event<'_>) {
        let meta = event.metadata();
        let mut m = Message::default();
        event.record(&mut m);
        let c = self.counts;
        let target = meta.target();
        let level = *meta.level();
        let counter = if target.starts_with(OPEN) {
            (level == Level::ERROR && m.0.contains("Received a close message")).then_some(&c.refused_ours)
        } else if target.starts_with(MANAGER) {
            if m.0.contains("Failed to accept link before deadline") {
                Some(&c.timed_out)
            } else if m.0.contains("preventing potential DoS") {
                Some(&c.turned_away)
            } else if m.0.contains("Max transports reached") {
                Some(&c.full)
            } else {
                None
            }
        } else if level == Level::DEBUG
            && !m.0.starts_with("New transport link accepted")
            && !m.0.contains("Max transports reached")
        {
            // The accepting side's one line per failed handshake.
            if m.0.contains("Invalid password") || m.0.contains("Invalid user") {
                Some(&c.wrong_key)
            } else {
                Some(&c.other)
            }
        } else {
            None
        };
        if let Some(counter) = counter {
            counter.fetch_add(1, Ordering::Relaxed);
        }
    }
    fn enter(&self, _: &span::Id) {}
    fn exit(&self, _: &span::Id) {}
}

static COUNTS: OnceLock<&'static Counts> = OnceLock::new();

/// Installs the capture as the process's tracing subscriber (once; later calls and a subscriber
/// set elsewhere leave it as it is) and returns the counts.
pub fn counts() -> &'static Counts {
    COUNTS.get_or_init(|| {
        let counts: &'static Counts = Box::leak(Box::default());
        let _ = tracing::subscriber::set_global_default(Capture { counts });
        counts
    })
}

/// The serving bridge's rate-limited report of failed incoming handshakes: at once for the first,
/// then at most one line per [`REPORT_EVERY`] with what failed since the last.
pub struct Reporter {
    counts: &'static Counts,
    reported: [u64; 5],
    last: Option<Instant>,
    accept_timeout: Duration,
    pending: usize,
}

impl Reporter {
    pub fn new(accept_timeout: Duration, pending: usize) -> Self {
        // Everything since the process started: its handshakes began when its session opened.
        Self { counts: self::counts(), reported: [0; 5], last: None, accept_timeout, pending }
    }

    /// The line to print now, if any.
    pub fn due(&mut self, now: Instant) -> Option<String> {
        if self.last.is_some_and(|t| now.duration_since(t) < REPORT_EVERY) {
            return None;
        }
        self.report(now)
    }

    /// The line of what failed since the last report, whenever the last was (at the end).
    pub fn report(&mut self, now: Instant) -> Option<String> {
        let now_counts = self.counts.incoming();
        let d: Vec<u64> = now_counts.iter().zip(self.reported).map(|(n, r)| n.saturating_sub(r)).collect();
        let total: u64 = d.iter().sum();
        if total == 0 {
            return None;
        }
        let since = match self.last {
            Some(t) => format!("in the last {:.0} s", now.duration_since(t).as_secs_f64()),
            None => "so far".into(),
        };
        self.reported = now_counts;
        self.last = Some(now);
        let mut parts = Vec::new();
        for (n, what) in d.iter().zip([
            "with a wrong key (user or password)".to_string(),
            format!("not completed within {} s", self.accept_timeout.as_secs_f64()),
            format!("turned away ({} handshakes pending)", self.pending),
            "malformed or closed by the other side".to_string(),
            "refused: as many sessions open as the run's host takes (Zenoh's max_sessions)".to_string(),
        ]) {
            if *n > 0 {
                parts.push(format!("{n} {what}"));
            }
        }
        Some(format!("bridge: {total} failed handshake(s) {since}: {}", parts.join(", ")))
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::net::{self, KeyFile, Side};

    fn key(dir: &std::path::Path, name: &str, password: &str) -> KeyFile {
        use std::os::unix::fs::PermissionsExt;
        let p = dir.join(name);
        std::fs::write(&p, format!("formation:{password}\n")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        KeyFile::load(&p).unwrap()
    }

    #[test]
    fn a_wrong_password_is_counted_on_both_sides_and_reported_once() {
        let counts = counts();
        let mut reporter = Reporter::new(net::ACCEPT_TIMEOUT, net::ACCEPT_PENDING);
        // What other tests of this process counted (they run beside this one), drained as a
        // report dated one period back, so that this test's report is due at once.
        let _ = reporter.report(Instant::now().checked_sub(REPORT_EVERY).unwrap());
        let dir = tempfile::tempdir().unwrap();
        let right = key(dir.path(), "right", "0123456789abcdef-right");
        let wrong = key(dir.path(), "wrong", "0123456789abcdef-wrong");
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let cfg = net::zenoh_config(&Side::Serve { listen: vec![endpoint.clone()] }, &right, net::DEFAULT_LEASE);
        let router = net::open(cfg.unwrap()).unwrap();
        let (wrong_before, refused_before) =
            (counts.wrong_key.load(Ordering::Relaxed), counts.refused_ours.load(Ordering::Relaxed));
        for _ in 0..3 {
            let cfg = net::zenoh_config(&Side::Join { connect: vec![endpoint.clone()] }, &wrong, net::DEFAULT_LEASE);
            assert!(net::open(cfg.unwrap()).is_err(), "a wrong password was let in");
        }
        let start = Instant::now();
        while counts.wrong_key.load(Ordering::Relaxed) < wrong_before + 3 && start.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(counts.wrong_key.load(Ordering::Relaxed) >= wrong_before + 3, "{counts:?}");
        assert!(counts.refused_ours.load(Ordering::Relaxed) >= refused_before + 3, "{counts:?}");
        let now = Instant::now();
        let line = reporter.due(now).expect("a report");
        assert!(line.contains("with a wrong key"), "{line}");
        // Rate-limited: nothing more within REPORT_EVERY, whatever fails meanwhile.
        counts.other.fetch_add(1, Ordering::Relaxed);
        assert_eq!(reporter.due(now + Duration::from_secs(1)), None);
        let later = reporter.due(now + REPORT_EVERY).expect("the next report");
        assert!(later.contains("1 malformed") && later.contains("in the last 10 s"), "{later}");
        drop(router);
    }

    #[test]
    fn a_full_run_host_is_counted_apart_from_a_wrong_key() {
        let counts = counts();
        let dir = tempfile::tempdir().unwrap();
        let right = key(dir.path(), "right", "0123456789abcdef-full");
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let mut cfg =
            net::zenoh_config(&Side::Serve { listen: vec![endpoint.clone()] }, &right, net::DEFAULT_LEASE).unwrap();
        cfg.insert_json5("transport/unicast/max_sessions", "1").unwrap();
        let router = net::open(cfg).unwrap();
        let join = || net::zenoh_config(&Side::Join { connect: vec![endpoint.clone()] }, &right, net::DEFAULT_LEASE);
        let first = net::open(join().unwrap()).expect("the first session");
        let mut reporter = Reporter::new(net::ACCEPT_TIMEOUT, net::ACCEPT_PENDING);
        // What other tests of this process counted (they run beside this one), drained as a
        // report dated one period back, so that this test's report is due at once.
        let _ = reporter.report(Instant::now().checked_sub(REPORT_EVERY).unwrap());
        let full_before = counts.full.load(Ordering::Relaxed);
        assert!(net::open(join().unwrap()).is_err(), "a second session was let in");
        let start = Instant::now();
        while counts.full.load(Ordering::Relaxed) == full_before && start.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(counts.full.load(Ordering::Relaxed) > full_before, "{counts:?}");
        let line = reporter.report(Instant::now()).expect("a report");
        assert!(line.contains("1 refused: as many sessions open as the run's host takes"), "{line}");
        drop((first, router));
    }
}
