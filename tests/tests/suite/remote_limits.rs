//! The bridge's limits across real processes: what a key holder's oversized message, and traffic
//! that never authenticates, cost the run's host and the robots of other hosts. Over loopback TCP
//! (two iceoryx2 domains stand for two hosts), with a watchdog; asserts on the recording.

use crate::remote_support::*;
use messages::plant_to_launch::CommandSource;
use std::path::Path;
use std::time::Duration;
use tests::*;
use zenoh::Wait;

/// `VmHWM` and `VmRSS` of `pid`, kB.
pub(crate) fn memory_kb(pid: u32) -> (u64, u64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let field = |name: &str| {
        let line = status.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("no {name} in {status}"));
        line.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap()
    };
    (field("VmHWM:"), field("VmRSS:"))
}

/// Ticks of `robot` whose command was fresh, and all ticks.
pub(crate) fn fresh(dir: &Path, robot: usize) -> (usize, usize) {
    let s = sources(dir, robot);
    (s.iter().filter(|s| **s == CommandSource::Fresh).count(), s.len())
}

/// At least 90 % of robot 2's and 3's ticks fresh (a loaded machine may make a few late), and
/// neither stopped at the end.
pub(crate) fn assert_remote_robots_mostly_fresh(dir: &Path, what: &str) {
    for robot in [2, 3] {
        let (fresh, all) = fresh(dir, robot);
        assert!(all > 0 && fresh * 10 >= all * 9, "{what}: robot {robot} fresh on {fresh} of {all} ticks");
        assert_eq!(sources(dir, robot).last(), Some(&CommandSource::Fresh), "{what}: robot {robot} at the end");
    }
}

#[test]
fn a_key_holders_oversized_message_raises_no_bridges_memory_and_the_run_goes_on() {
    // It counts the fresh commands of a realtime run (at least 90 %): shared, beside builds at a
    // load of 7.6, robot 2 was fresh on 121 of 201 ticks. The key holder (this test's thread)
    // stays on the normal scheduler.
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let password = "0123456789abcdef-oversized";
    let key = key_file(tmp.path(), "key", password);
    let (a, b) = (unique_domain("bigA"), unique_domain("bigB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let args = remote_args("realtime", "10", "2,3", &endpoint, &key, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    wait_joined(&a, &[2, 3]);
    let serving = pid_of(&a, "bridge", None).expect("the run's bridge");
    let joined = bridge.pid();
    let before = [memory_kb(serving), memory_kb(joined)];
    // A reader of the probe keys, and the key holder that sends 100 MB on a key nobody else
    // listens to and on a command key (the serving bridge subscribes to those), then a small probe.
    let reader = hostile::open(&endpoint, password).expect("the reader connects");
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::<(String, usize)>::new()));
    let _probe = {
        let seen = seen.clone();
        reader
            .declare_subscriber("formation/probe/**")
            .callback(move |s| seen.lock().unwrap().push((s.key_expr().to_string(), s.payload().len())))
            .wait()
            .unwrap()
    };
    let sender = hostile::open_patient(&endpoint, password).expect("the key holder connects");
    let big = vec![0x5au8; 100 << 20];
    let started = std::time::Instant::now();
    for key in ["formation/probe/big", "formation/command/2/hostb/0000000000000001"] {
        sender.put(key, big.clone()).congestion_control(zenoh::qos::CongestionControl::Block).wait().unwrap();
    }
    drop(big);
    let sent_in = started.elapsed();
    // The probe after them on the same link and priority: once it arrived, the run's host had
    // taken in (and dropped) the big ones.
    let arrived = wait_until(Duration::from_secs(30), || {
        let _ = sender.put("formation/probe/small", b"small".to_vec()).wait();
        std::thread::sleep(Duration::from_millis(100));
        seen.lock().unwrap().iter().any(|(k, _)| k.ends_with("small"))
    });
    let after = [memory_kb(serving), memory_kb(joined)];
    let _ = sender.close().wait();
    let _ = reader.close().wait();
    let launched = run.wait(WATCHDOG);
    let bridged = bridge.wait(Duration::from_secs(30));
    for agent in agents {
        ok(&agent.wait(Duration::from_secs(30)), "agent");
    }
    println!(
        "sent in {sent_in:?}; VmHWM, VmRSS (kB) before {before:?}, after {after:?}; the reader saw {:?}",
        seen.lock().unwrap()
    );
    assert!(arrived, "the probe never arrived after the big messages:\n{}", tail(&launched.stderr, 20));
    assert!(
        seen.lock().unwrap().iter().all(|(_, len)| *len < 1 << 20),
        "a 100 MB message went through the run's host: {:?}",
        seen.lock().unwrap()
    );
    // Within 16 MB of what it held before, peak and resident (two 100 MB messages went by).
    for (who, (b, a)) in ["the serving bridge", "the joined bridge"].iter().zip(before.iter().zip(after.iter())) {
        assert!(a.0 < b.0 + 16 * 1024, "{who}: peak memory {} kB before, {} kB after", b.0, a.0);
        assert!(a.1 < b.1 + 16 * 1024, "{who}: resident memory {} kB before, {} kB after", b.1, a.1);
    }
    ok(&launched, "remote run");
    ok(&bridged, "bridge B");
    assert!(bridged.stderr.contains("the run ended (stop)"), "{}", tail(&bridged.stderr, 20));
    assert_remote_robots_mostly_fresh(&out, "after the big messages");
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

/// Robot 2's and 3's ticks never stopped (no command missing more than the hold allows) and at
/// least 90 % fresh; `what` and the not fresh ticks in the message.
pub(crate) fn assert_never_stopped(dir: &Path, what: &str) {
    for robot in [2, 3] {
        let s = sources(dir, robot);
        let (fresh, all) = fresh(dir, robot);
        assert!(
            !s.contains(&CommandSource::Stopped) && fresh * 10 >= all * 9,
            "{what}: robot {robot} fresh on {fresh} of {all} ticks: {:?}",
            not_fresh(&s)
        );
    }
}

/// Until `stop` or `limit` (at most 40,000 tokens): as host C (`user`, `password`), asks for the
/// run to get a bind, then declares and drops valid agent tokens for its own robot 3, each of a
/// new pid, about 1000 a second; returns how many.
pub(crate) fn churn_tokens(
    endpoint: &str,
    user: &str,
    password: &str,
    stop: &std::sync::atomic::AtomicBool,
    limit: Duration,
) -> u64 {
    let s = (0..100).find_map(|_| {
        std::thread::sleep(Duration::from_millis(200));
        hostile::open_as(endpoint, user, password)
    });
    let s = s.expect("C's key holder connects");
    let start = std::time::Instant::now();
    let bind = (0..50).find_map(|_| {
        let question = [&[7u8; bridge::net::NONCE][..], user.as_bytes()].concat();
        let replies = s
            .get(bridge::net::keys::RUN)
            .payload(question)
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(1))
            .wait()
            .ok()?;
        let reply = replies.recv().ok()?;
        let bytes = reply.result().ok()?.payload().to_bytes().to_vec();
        let proof = bridge::net::proof("", b"").len();
        bridge::net::parse_answer_body(bytes.get(proof..)?).map(|(bind, _, _)| bind)
    });
    let bind = bind.expect("the run's host answered C's key holder");
    let mut n = 0u64;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) && start.elapsed() < limit && n < 40_000 {
        let pid = 100_000 + n as u32;
        let key = bridge::net::keys::agent_token(3, "hostc", &bind, pid);
        if let Ok(t) = s.liveliness().declare_token(key).wait() {
            std::thread::sleep(Duration::from_micros(500));
            drop(t);
            n += 1;
        }
        std::thread::sleep(Duration::from_micros(500));
    }
    let _ = s.close().wait();
    n
}

