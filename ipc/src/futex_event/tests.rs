//! The futex event's own tests: the word's protocol (a wake only for a sleeper, EINTR retried
//! toward the same deadline), the event stack over it (notify and wait, timed waits on time and
//! without CPU), and other processes: a notifier killed with -9 while the listener sleeps and
//! while it notifies, a listener stopped and continued, a listener asked to terminate; the shared
//! memory is gone after each.
//!
//! The other processes are this test binary run again with `FUTEX_EVENT_TEST_CHILD` set: the test
//! `child` then plays the role named there (and passes trivially in a normal run).

use super::*;
use iceoryx2::prelude::SemanticString as _;
use iceoryx2_cal::event::{Event, EventId, Listener as _, ListenerBuilder as _, Notifier as _, NotifierBuilder as _};
use iceoryx2_cal::named_concept::{NamedConceptBuilder as _, NamedConceptConfiguration as _, NamedConceptMgmt};
use std::io::{BufRead, BufReader, Lines};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize};
use std::time::Instant;

type Ev = FutexShmCountingBitSet;
type Cfg = <Ev as NamedConceptMgmt>::Configuration;
type Lis = <Ev as Event<RelocatableCountingBitSet>>::Listener;
type Not = <Ev as Event<RelocatableCountingBitSet>>::Notifier;

/// How late a wake-up may be on this shared, loaded machine (typically it is tens of µs).
const SLACK: Duration = Duration::from_millis(150);

const CHILD_ENV: &str = "FUTEX_EVENT_TEST_CHILD";
const PREFIX_ENV: &str = "FUTEX_EVENT_TEST_PREFIX";
const TIMEOUT_ENV: &str = "FUTEX_EVENT_TEST_TIMEOUT_MS";
const LISTENER: &[u8] = b"listener";

/// A file prefix no other test (and no other run of this test) uses.
fn unique_prefix() -> String {
    static N: AtomicUsize = AtomicUsize::new(0);
    format!("futex_test_{}_{}_", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

fn config(prefix: &str) -> Cfg {
    Cfg::default().prefix(&FileName::new(prefix.as_bytes()).unwrap())
}

fn listener(cfg: &Cfg) -> Lis {
    <Ev as Event<RelocatableCountingBitSet>>::ListenerBuilder::new(&FileName::new(LISTENER).unwrap())
        .config(cfg)
        .create()
        .unwrap()
}

fn notifier(cfg: &Cfg) -> Not {
    <Ev as Event<RelocatableCountingBitSet>>::NotifierBuilder::new(&FileName::new(LISTENER).unwrap())
        .config(cfg)
        .open()
        .unwrap()
}

/// The files of `prefix` in /dev/shm.
fn shm_files(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with(prefix))
        .collect()
}

/// This thread's CPU time and voluntary context switches so far.
fn thread_usage() -> (Duration, i64) {
    // SAFETY: an all-zero rusage is valid; getrusage fills it.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `ru` is a valid, writable rusage.
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) }, 0);
    let tv = |t: libc::timeval| Duration::new(t.tv_sec as u64, t.tv_usec as u32 * 1000);
    (tv(ru.ru_utime) + tv(ru.ru_stime), ru.ru_nvcsw)
}

fn assert_on_time(elapsed: Duration, due: Duration) {
    assert!(elapsed >= due, "woke early: {elapsed:?} < {due:?}");
    assert!(elapsed < due + SLACK, "woke late: {elapsed:?} for {due:?}");
}

// ---- the word ----

#[test]
fn a_notify_makes_the_wake_call_only_for_a_sleeping_waiter() {
    let m = Arc::new(FutexMgmt::new());
    assert!(!m.notify(), "nobody sleeps: no system call");
    assert!(!m.notify(), "still nobody");
    assert!(m.try_take());
    assert!(!m.try_take(), "two notifies before a look are one notification");

    let waiter = {
        let m = m.clone();
        std::thread::spawn(move || m.wait(None, || false))
    };
    while m.word.load(Ordering::SeqCst) & SLEEPING == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(Duration::from_millis(20));
    assert!(m.notify(), "the waiter sleeps: the notifier wakes it");
    assert!(!m.notify(), "the first notify cleared SLEEPING: no second wake call");
    assert_eq!(waiter.join().unwrap(), Ok(true));
    m.try_take(); // the second notify, unless the waiter took both as one
    assert_eq!(m.word.load(Ordering::SeqCst), 0, "idle again");
}

#[test]
fn a_wait_takes_a_pending_notification_at_once_and_a_past_deadline_ends_it() {
    let m = FutexMgmt::new();
    m.notify();
    let start = Instant::now();
    assert_eq!(m.wait(deadline_after(Duration::from_secs(5)).as_ref(), || false), Ok(true));
    assert!(start.elapsed() < SLACK);
    assert_eq!(m.wait(deadline_after(Duration::ZERO).as_ref(), || false), Ok(false));
    assert_eq!(m.word.load(Ordering::SeqCst), 0, "a timed-out waiter no longer says it sleeps");
    assert!(deadline_after(Duration::MAX).is_none(), "beyond a timespec: no deadline");
}

static HANDLED: AtomicUsize = AtomicUsize::new(0);

extern "C" fn count_signal(_: libc::c_int) {
    HANDLED.fetch_add(1, Ordering::SeqCst);
}

/// A SIGUSR1 handler without SA_RESTART (a timed futex wait is never restarted after a handler
/// anyway): every SIGUSR1 sent to a sleeping thread makes its futex call fail with EINTR.
fn install_sigusr1_handler() {
    // SAFETY: an all-zero sigaction with a handler that only touches an atomic.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = count_signal as *const () as libc::sighandler_t;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGUSR1, &action, std::ptr::null_mut());
    }
}

/// Runs `m.wait` for `timeout` on a thread that gets SIGUSR1 at each of `at`; returns what it
/// returned, how long it took and how often it was asked whether to stop.
fn wait_under_signals(
    timeout: Duration,
    at: &[Duration],
    stop: bool,
) -> (Result<bool, FutexWaitError>, Duration, usize) {
    install_sigusr1_handler();
    let m = Arc::new(FutexMgmt::new());
    let tid = Arc::new(AtomicU64::new(0));
    let waiter = {
        let (m, tid) = (m.clone(), tid.clone());
        std::thread::spawn(move || {
            // SAFETY: pthread_self has no preconditions.
            tid.store(unsafe { libc::pthread_self() } as u64, Ordering::SeqCst);
            let start = Instant::now();
            let mut asked = 0;
            let r = m.wait(deadline_after(timeout).as_ref(), || {
                asked += 1;
                stop
            });
            (r, start.elapsed(), asked)
        })
    };
    while tid.load(Ordering::SeqCst) == 0 || m.word.load(Ordering::SeqCst) & SLEEPING == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    let start = Instant::now();
    for t in at {
        std::thread::sleep(t.saturating_sub(start.elapsed()));
        if m.word.load(Ordering::SeqCst) & SLEEPING != 0 {
            // SAFETY: the waiter thread is alive (it sleeps, SLEEPING is set) and handles SIGUSR1.
            unsafe { libc::pthread_kill(tid.load(Ordering::SeqCst) as libc::pthread_t, libc::SIGUSR1) };
        }
    }
    waiter.join().unwrap()
}

#[test]
fn eintr_is_retried_toward_the_same_absolute_deadline() {
    let timeout = Duration::from_millis(600);
    let (r, elapsed, asked) =
        wait_under_signals(timeout, &[Duration::from_millis(200), Duration::from_millis(400)], false);
    assert_eq!(r, Ok(false), "no notification: a timeout");
    assert_eq!(asked, 2, "both signals interrupted the sleep");
    // A relative timeout restarted after each signal would end at 1000 ms.
    assert_on_time(elapsed, timeout);
    eprintln!("600 ms wait, SIGUSR1 at 200 and 400 ms: ended after {elapsed:?}");
}

#[test]
fn eintr_ends_the_wait_when_the_caller_says_so() {
    let (r, elapsed, asked) = wait_under_signals(Duration::from_secs(5), &[Duration::from_millis(200)], true);
    assert_eq!(r, Err(FutexWaitError::Interrupted));
    assert_eq!(asked, 1);
    assert!(elapsed < Duration::from_millis(200) + SLACK, "{elapsed:?}");
}

// ---- the event over it ----

#[test]
fn notifications_reach_the_listener_with_their_ids_and_counts() {
    let prefix = unique_prefix();
    let cfg = config(&prefix);
    let l = listener(&cfg);
    let n = notifier(&cfg);
    assert_eq!(l.try_wait(|_| ()).unwrap(), 0);
    n.notify(EventId::new(3)).unwrap();
    n.notify(EventId::new(3)).unwrap();
    n.notify(EventId::new(7)).unwrap();
    let mut got = Vec::new();
    let count = l.timed_wait(|a| got.push((a.id.as_value(), a.count)), Duration::from_secs(5)).unwrap();
    got.sort();
    assert_eq!((count, got), (3, vec![(3, 2), (7, 1)]));
    assert_eq!(l.try_wait(|_| ()).unwrap(), 0, "all taken in");

    // A notifier on another thread wakes a listener that sleeps.
    let t = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(100));
        n.notify(EventId::new(1)).unwrap();
    });
    let start = Instant::now();
    let count = l.timed_wait(|_| (), Duration::from_secs(5)).unwrap();
    t.join().unwrap();
    assert_eq!(count, 1);
    assert_on_time(start.elapsed(), Duration::from_millis(100));
    assert!(Ev::does_exist_cfg(&FileName::new(LISTENER).unwrap(), &cfg).unwrap());
    drop(l);
    assert!(!Ev::does_exist_cfg(&FileName::new(LISTENER).unwrap(), &cfg).unwrap());
    assert_eq!(shm_files(&prefix), Vec::<String>::new());
}

#[test]
fn a_timed_wait_sleeps_in_the_kernel_until_its_deadline() {
    let prefix = unique_prefix();
    let l = listener(&config(&prefix));
    for timeout in [Duration::from_millis(1), Duration::from_millis(20), Duration::from_secs(1)] {
        let (cpu0, switches0) = thread_usage();
        let start = Instant::now();
        assert_eq!(l.timed_wait(|_| (), timeout).unwrap(), 0);
        let elapsed = start.elapsed();
        let (cpu1, switches1) = thread_usage();
        let (cpu, switches) = (cpu1 - cpu0, switches1 - switches0);
        eprintln!("timed wait {timeout:?}: woke after {elapsed:?}, {cpu:?} of CPU, {switches} voluntary switches");
        assert_on_time(elapsed, timeout);
        // One sleep, no polling: a polling wait (iceoryx2 0.10's semaphore) spends milliseconds.
        assert!(switches <= 2, "{switches} voluntary context switches: the wait polls");
        assert!(cpu < Duration::from_millis(5), "{cpu:?} of CPU in a {timeout:?} wait");
    }
    let start = Instant::now();
    assert_eq!(l.timed_wait(|_| (), Duration::ZERO).unwrap(), 0);
    assert!(start.elapsed() < SLACK, "a zero timeout only looks");
}

// ---- other processes ----

/// A child process, killed (if still running) when the test is done with it, also when it fails.
struct Kid(Child);

impl Drop for Kid {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs this test binary again as `role`, on the listener of `prefix`; its stdout lines.
fn spawn_child(role: &str, prefix: &str, timeout: Duration) -> (Kid, Lines<BufReader<ChildStdout>>) {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "futex_event::tests::child", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, role)
        .env(PREFIX_ENV, prefix)
        .env(TIMEOUT_ENV, timeout.as_millis().to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let lines = BufReader::new(child.stdout.take().unwrap()).lines();
    (Kid(child), lines)
}

/// The next report of the child's own (`FUTEX …`), without the tag (libtest may print its
/// `test … ` before it on the same line).
fn next_report(lines: &mut Lines<BufReader<ChildStdout>>) -> String {
    for line in lines.by_ref() {
        let line = line.unwrap();
        if let Some(at) = line.find("FUTEX ") {
            return line[at + "FUTEX ".len()..].to_string();
        }
    }
    panic!("the child ended without a report");
}

fn signal(child: &Kid, signal: libc::c_int) {
    // SAFETY: kill only sends a signal to our own child, which we have not reaped.
    assert_eq!(unsafe { libc::kill(child.0.id() as libc::pid_t, signal) }, 0);
}

/// The roles of a child process. A waiter prints `FUTEX ready`, then after its one timed wait
/// `FUTEX <ok|interrupt|fail> <notifications> <ms>`; a notifier prints `FUTEX ready` once its
/// notifier is open.
#[test]
fn child() {
    let Ok(role) = std::env::var(CHILD_ENV) else { return };
    let cfg = config(&std::env::var(PREFIX_ENV).unwrap());
    match role.as_str() {
        "waiter" => {
            let timeout = Duration::from_millis(std::env::var(TIMEOUT_ENV).unwrap().parse().unwrap());
            crate::catch_termination(); // as in every process of a run
            let l = listener(&cfg);
            // SAFETY: gettid has no preconditions.
            println!("FUTEX ready {}", unsafe { libc::gettid() });
            let start = Instant::now();
            let mut count = 0;
            let result = match l.timed_wait(|a| count += a.count, timeout) {
                Ok(_) => "ok",
                Err(ListenerWaitError::InterruptSignal) => "interrupt",
                Err(_) => "fail",
            };
            println!("FUTEX {result} {count} {}", start.elapsed().as_millis());
        }
        "sleeping-notifier" => {
            let _n = notifier(&cfg);
            println!("FUTEX ready");
            std::thread::sleep(Duration::from_secs(60));
        }
        "busy-notifier" => {
            let n = notifier(&cfg);
            println!("FUTEX ready");
            for i in 0.. {
                n.notify(EventId::new(i % 8)).unwrap();
            }
        }
        other => panic!("no role `{other}`"),
    }
}

#[test]
fn a_notifier_killed_while_the_listener_sleeps_leaves_it_to_time_out() {
    let prefix = unique_prefix();
    let cfg = config(&prefix);
    let l = listener(&cfg);
    let (mut child, mut lines) = spawn_child("sleeping-notifier", &prefix, Duration::ZERO);
    assert_eq!(next_report(&mut lines), "ready");
    let killer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(200));
        child.0.kill().unwrap();
        child.0.wait().unwrap()
    });
    let start = Instant::now();
    assert_eq!(l.timed_wait(|_| (), Duration::from_secs(1)).unwrap(), 0);
    assert_on_time(start.elapsed(), Duration::from_secs(1));
    assert_eq!(killer.join().unwrap().code(), None, "killed by SIGKILL");
    // The listener still works for a live notifier.
    notifier(&cfg).notify(EventId::new(0)).unwrap();
    assert_eq!(l.timed_wait(|_| (), Duration::from_secs(1)).unwrap(), 1);
    drop(l);
    assert_eq!(shm_files(&prefix), Vec::<String>::new());
}

#[test]
fn a_notifier_killed_while_notifying_leaves_the_listener_in_order() {
    let prefix = unique_prefix();
    let cfg = config(&prefix);
    let l = listener(&cfg);
    let (mut child, mut lines) = spawn_child("busy-notifier", &prefix, Duration::ZERO);
    assert_eq!(next_report(&mut lines), "ready");
    // Each wait hears notifications; a wait may also return with none (the handshake of
    // `EventImpl` can leave a notification state whose bits the previous wait already took),
    // but never more such returns than real ones.
    let (mut heard, mut empty) = (0, 0);
    while heard < 200 {
        match l.timed_wait(|_| (), Duration::from_secs(5)).unwrap() {
            0 => empty += 1,
            _ => heard += 1,
        }
    }
    assert!(empty <= heard, "{empty} empty returns for {heard} notified ones");
    // SIGKILL lands anywhere in its loop: between the event bit and the word, or mid-handshake.
    child.0.kill().unwrap();
    child.0.wait().unwrap();
    l.try_wait(|_| ()).unwrap();
    // Nothing more comes: the waits of the next 300 ms sleep and hear nothing (at most one stale
    // wake-up of the handshake, with no notification in it).
    let start = Instant::now();
    let due = Duration::from_millis(300);
    let (mut heard, mut waits) = (0, 0);
    while let Some(left) = due.checked_sub(start.elapsed()).filter(|l| !l.is_zero()) {
        heard += l.timed_wait(|_| (), left).unwrap();
        waits += 1;
    }
    assert_eq!(heard, 0);
    assert!(waits <= 2, "{waits} waits in 300 ms: the listener spins");
    assert_on_time(start.elapsed(), due);
    // A new notifier wakes it at once.
    let n = notifier(&cfg);
    let t = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(50));
        n.notify(EventId::new(5)).unwrap();
    });
    let mut ids = Vec::new();
    let start = Instant::now();
    assert_eq!(l.timed_wait(|a| ids.push(a.id.as_value()), Duration::from_secs(5)).unwrap(), 1);
    assert_on_time(start.elapsed(), Duration::from_millis(50));
    assert_eq!(ids, vec![5]);
    t.join().unwrap();
    drop(l);
    assert_eq!(shm_files(&prefix), Vec::<String>::new());
}

/// A waiter child on a fresh prefix, `timeout` long, stopped at `stop` and continued at `cont`
/// (from its ready), notified at `notify` if given; its report and the prefix.
fn stop_and_continue(timeout: Duration, stop: Duration, cont: Duration, notify: Option<Duration>) -> (String, String) {
    let prefix = unique_prefix();
    let (mut child, mut lines) = spawn_child("waiter", &prefix, timeout);
    assert!(next_report(&mut lines).starts_with("ready"));
    let start = Instant::now();
    std::thread::sleep(stop);
    signal(&child, libc::SIGSTOP);
    if let Some(at) = notify {
        std::thread::sleep(at.saturating_sub(start.elapsed()));
        notifier(&config(&prefix)).notify(EventId::new(1)).unwrap();
    }
    std::thread::sleep(cont.saturating_sub(start.elapsed()));
    signal(&child, libc::SIGCONT);
    let report = next_report(&mut lines);
    assert!(child.0.wait().unwrap().success());
    (report, prefix)
}

fn parse_report(report: &str) -> (String, u64, Duration) {
    let f: Vec<&str> = report.split(' ').collect();
    (f[0].to_string(), f[1].parse().unwrap(), Duration::from_millis(f[2].parse().unwrap()))
}

#[test]
fn a_listener_stopped_and_continued_keeps_its_deadline() {
    // Continued before its deadline: it sleeps on to the deadline (iceoryx2's handler catches
    // SIGCONT, so the futex call fails with EINTR and is retried).
    let (report, prefix) =
        stop_and_continue(Duration::from_secs(1), Duration::from_millis(100), Duration::from_millis(300), None);
    let (result, count, elapsed) = parse_report(&report);
    assert_eq!((result.as_str(), count), ("ok", 0), "{report}");
    assert_on_time(elapsed, Duration::from_secs(1));
    assert_eq!(shm_files(&prefix), Vec::<String>::new());

    // Continued after its deadline: it returns at once.
    let (report, prefix) =
        stop_and_continue(Duration::from_millis(300), Duration::from_millis(100), Duration::from_millis(800), None);
    let (result, count, elapsed) = parse_report(&report);
    assert_eq!((result.as_str(), count), ("ok", 0), "{report}");
    assert_on_time(elapsed, Duration::from_millis(800) - Duration::from_millis(30));
    assert_eq!(shm_files(&prefix), Vec::<String>::new());

    // Notified while stopped: it wakes with the notification when continued.
    let (report, prefix) = stop_and_continue(
        Duration::from_secs(5),
        Duration::from_millis(100),
        Duration::from_millis(500),
        Some(Duration::from_millis(250)),
    );
    let (result, count, elapsed) = parse_report(&report);
    assert_eq!((result.as_str(), count), ("ok", 1), "{report}");
    assert_on_time(elapsed, Duration::from_millis(500) - Duration::from_millis(30));
    assert_eq!(shm_files(&prefix), Vec::<String>::new());
}

#[test]
fn sigterm_ends_a_sleeping_listeners_wait() {
    let prefix = unique_prefix();
    let (mut child, mut lines) = spawn_child("waiter", &prefix, Duration::from_secs(5));
    let tid: libc::pid_t = next_report(&mut lines).strip_prefix("ready ").unwrap().parse().unwrap();
    std::thread::sleep(Duration::from_millis(200));
    // To the waiting thread: a process-directed SIGTERM may be handled by another thread of the
    // child (libtest's main thread), which leaves the futex call alone.
    // SAFETY: tgkill sends a signal to a thread of our own, unreaped child.
    let sent = unsafe { libc::syscall(libc::SYS_tgkill, child.0.id() as libc::pid_t, tid, libc::SIGTERM) };
    assert_eq!(sent, 0);
    let (result, _, elapsed) = parse_report(&next_report(&mut lines));
    assert_eq!(result, "interrupt");
    assert!(elapsed < Duration::from_millis(200) + SLACK, "{elapsed:?}");
    assert!(child.0.wait().unwrap().success());
    assert_eq!(shm_files(&prefix), Vec::<String>::new());
}
