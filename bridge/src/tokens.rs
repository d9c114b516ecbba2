//! The agent tokens the serving bridge hears, kept so that no host's churn of tokens delays
//! another's robots: Zenoh's callback only notes the newest event per key (it never blocks
//! Zenoh's threads, and a key put and dropped a thousand times between two looks is one entry),
//! and the main loop takes what came, after forwarding the sensing samples, and changes whom it
//! stands in for only when the tokens that stand say so.

use crate::net::keys::{self, AgentKey};
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::sample::SampleKind;

/// The most keys noted between two looks of the main loop, and the most live tokens kept; past
/// them a new key is left out (counted), an old one still updated.
pub const MAX_KEYS: usize = 4096;

/// Token events by key, newest last (filled by Zenoh's callback).
#[derive(Default)]
pub struct Inbox {
    pending: Mutex<HashMap<String, SampleKind>>,
    /// Events of new keys left out because [`MAX_KEYS`] were pending.
    pub left_out: AtomicU64,
}

impl Inbox {
    /// Notes one event (called by Zenoh; takes a lock for an insert only).
    pub fn note(&self, key: &str, kind: SampleKind) {
        let Ok(mut p) = self.pending.lock() else {
            return;
        };
        if let Some(k) = p.get_mut(key) {
            *k = kind;
        } else if p.len() < MAX_KEYS {
            p.insert(key.to_string(), kind);
        } else {
            self.left_out.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// What came since the last call.
    pub fn take(&self) -> HashMap<String, SampleKind> {
        self.pending.lock().map(|mut p| std::mem::take(&mut *p)).unwrap_or_default()
    }

    /// A callback for Zenoh's liveliness subscriber.
    pub fn callback(self: &Arc<Self>) -> impl Fn(zenoh::sample::Sample) + Send + Sync + 'static {
        let me = self.clone();
        move |s| me.note(s.key_expr().as_str(), s.kind())
    }
}

/// A live agent token whose tag the run's host checked.
#[derive(Debug, Clone)]
pub struct Live {
    pub key: AgentKey,
    /// The order it was first heard in (the first of a robot's tokens stands for it).
    pub seq: u64,
    /// A stand-in for it was tried and refused: not tried again.
    pub refused: bool,
}

/// The live, checked agent tokens of other hosts, by key.
#[derive(Default)]
pub struct Known {
    pub live: HashMap<String, Live>,
    next: u64,
    /// Tokens left out because [`MAX_KEYS`] were live.
    pub left_out: u64,
}

impl Known {
    /// Applies a batch of events; `check` says whether a put token's key is valid (a bind of ours
    /// and its tag). Returns the keys newly live.
    pub fn apply(
        &mut self,
        events: HashMap<String, SampleKind>,
        mut check: impl FnMut(&AgentKey) -> bool,
    ) -> Vec<String> {
        let mut new = Vec::new();
        // Sorted, so that the same events give the same order of first hearing.
        let mut events: Vec<(String, SampleKind)> = events.into_iter().collect();
        events.sort_by(|a, b| a.0.cmp(&b.0));
        for (key, kind) in events {
            match kind {
                SampleKind::Delete => {
                    self.live.remove(&key);
                }
                SampleKind::Put if self.live.contains_key(&key) => {}
                SampleKind::Put => {
                    let Some(k) = keys::parse_agent(&key) else {
                        continue;
                    };
                    if !check(&k) {
                        continue;
                    }
                    if self.live.len() >= MAX_KEYS {
                        self.left_out += 1;
                        continue;
                    }
                    self.next += 1;
                    self.live.insert(key.clone(), Live { key: k, seq: self.next, refused: false });
                    new.push(key);
                }
            }
        }
        new
    }

    /// The token that should stand for robot `id`: its first live one not refused.
    pub fn first_for(&self, id: u32) -> Option<(&String, &Live)> {
        self.live.iter().filter(|(_, l)| l.key.id == id && !l.refused).min_by_key(|(_, l)| l.seq)
    }
}

/// At most this many stand-ins for one robot per [`STAND_WINDOW`]: standing in (an iceoryx2 node,
/// its subscriber and lock, a Zenoh publisher and token) costs milliseconds of the thread that
/// forwards every robot's sensing, and a host that declared and dropped its robot's token 1000
/// times a second would spend it there. An agent that restarts comes back at once.
pub const STAND_INS: usize = 4;
pub const STAND_WINDOW: Duration = Duration::from_secs(1);

/// The stand-ins of each robot in the last [`STAND_WINDOW`].
#[derive(Default)]
pub struct Budget {
    recent: HashMap<u32, VecDeque<Instant>>,
}

impl Budget {
    /// Whether robot `id` may be stood in for at `now`.
    pub fn allows(&mut self, id: u32, now: Instant) -> bool {
        let q = self.recent.entry(id).or_default();
        while q.front().is_some_and(|t| now.duration_since(*t) >= STAND_WINDOW) {
            q.pop_front();
        }
        q.len() < STAND_INS
    }

    /// Counts a stand-in (tried) of robot `id` at `now`.
    pub fn spend(&mut self, id: u32, now: Instant) {
        self.recent.entry(id).or_default().push_back(now);
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::net::Bind;

    #[test]
    fn churn_is_one_entry_per_key_and_the_newest_event_wins() {
        let inbox = Inbox::default();
        for _ in 0..1000 {
            inbox.note("formation/agent/3/c/x/1/t", SampleKind::Put);
            inbox.note("formation/agent/3/c/x/1/t", SampleKind::Delete);
        }
        let got = inbox.take();
        assert_eq!(got.len(), 1);
        assert_eq!(got.values().next(), Some(&SampleKind::Delete));
        assert!(inbox.take().is_empty());
        for i in 0..MAX_KEYS + 10 {
            inbox.note(&format!("k/{i}"), SampleKind::Put);
        }
        assert_eq!(inbox.take().len(), MAX_KEYS);
        assert_eq!(inbox.left_out.load(Ordering::Relaxed), 10);
    }

    #[test]
    fn a_robot_is_stood_in_for_at_most_four_times_a_second() {
        let mut b = Budget::default();
        let t0 = Instant::now();
        for k in 0..STAND_INS as u64 {
            assert!(b.allows(2, t0 + Duration::from_millis(k)));
            b.spend(2, t0 + Duration::from_millis(k));
        }
        assert!(!b.allows(2, t0 + Duration::from_millis(500)));
        assert!(b.allows(3, t0 + Duration::from_millis(500)), "another robot's budget is its own");
        assert!(b.allows(2, t0 + STAND_WINDOW));
    }

    #[test]
    fn a_robots_first_checked_token_stands_for_it_until_it_goes() {
        let (b, c) = (Bind::fresh(), Bind::fresh());
        let first = keys::agent_token(2, "b", &b, 10);
        let second = keys::agent_token(2, "c", &c, 11);
        let forged = "formation/agent/2/d/00000000deadbeef/12/0123456789abcdef".to_string();
        let mut known = Known::default();
        let check = |k: &AgentKey| k.instance == b.instance || k.instance == c.instance;
        let batch = |keys: &[(&String, SampleKind)]| keys.iter().map(|(k, v)| ((*k).clone(), *v)).collect();
        assert_eq!(
            known.apply(batch(&[(&first, SampleKind::Put), (&forged, SampleKind::Put)]), check),
            vec![first.clone()]
        );
        known.apply(batch(&[(&second, SampleKind::Put)]), check);
        assert_eq!(known.first_for(2).map(|(k, _)| k), Some(&first));
        // The first goes; the second stands, whatever order the batch held them in.
        known.apply(batch(&[(&first, SampleKind::Delete)]), check);
        assert_eq!(known.first_for(2).map(|(k, _)| k), Some(&second));
        known.live.get_mut(&second).unwrap().refused = true;
        assert!(known.first_for(2).is_none());
        assert!(known.first_for(3).is_none());
    }
}
