//! The tests of `remote_limits` that hold `realtime()` or `exclusive()` (see `alone`): idle_connections_from_a_host_that_goes_silent_stall_no_remote_robot, bursts_of_idle_connections_expiring_together_delay_no_remote_robot, token_churn_on_a_hosts_own_robot_delays_no_other_hosts_robot.

use crate::remote_support::*;
use messages::plant_to_launch::CommandSource;
use std::time::Duration;
use tests::*;
#[allow(unused_imports)]
use crate::remote_limits::*;

#[test]
fn idle_connections_from_a_host_that_goes_silent_stall_no_remote_robot() {
    // Counts late commands of a realtime run: alone.
    let _cpu = realtime();
    let tag = format!("{}i", std::process::id() % 100_000);
    let Some(ns) = Netns::create(&tag) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-silent-host");
    let (a, b) = (unique_domain("silentA"), unique_domain("silentB"));
    let (addr, port) = (Netns::ADDRS[0], 17448);
    let endpoint = format!("tcp/{addr}:{port}");
    let out = tmp.path().join("run");
    // The run's host and the joined bridge in namespace A (their link stays up); the attacker in B.
    let mut args: Vec<String> = ns.prefix(0).iter().map(|s| s.to_string()).collect();
    args.push(bin("launch").display().to_string());
    args.extend(remote_args("realtime", "12", "2,3", &endpoint, &key, &out));
    args.extend(["--domain".into(), a.clone()]);
    let mut cmd = std::process::Command::new(&args[0]);
    cmd.args(&args[1..]);
    let run = Watched::spawn(cmd, "launch in namespace A");
    let bridge = start_bridge(&ns.prefix(0), &b, &endpoint, &key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    wait_joined(&a, &[2, 3]);
    // Five connections that never say a word, from host B, which then goes silent.
    let opens: String = (3..8).map(|fd| format!("exec {fd}<>/dev/tcp/{addr}/{port}; ")).collect();
    let mut idle = std::process::Command::new("ip");
    idle.args(["netns", "exec", &ns.names[1], "bash", "-c", &format!("{opens}exec sleep 30")]);
    let idle = Watched::spawn(idle, "five idle connections from host B");
    let connected = wait_until(Duration::from_secs(10), || {
        std::fs::read_link(format!("/proc/{}/fd/7", idle.pid())).is_ok_and(|l| l.to_string_lossy().contains("socket"))
    });
    assert!(connected, "the idle connections never connected");
    ns.link_b(&tag, false);
    // Their accept timeout (2 s) passes, and the run's host closes them towards a silent host.
    let from = recorded_ticks(&out);
    let launched = run.wait(WATCHDOG);
    let bridged = bridge.wait(Duration::from_secs(30));
    drop(idle);
    for agent in agents {
        ok(&agent.wait(Duration::from_secs(30)), "agent");
    }
    ok(&launched, "remote run");
    ok(&bridged, "bridge B");
    assert!(launched.stderr.contains("5 not completed within 2 s"), "{}", tail(&launched.stderr, 20));
    assert!(!bridged.stderr.contains("lost the run's host"), "{}", tail(&bridged.stderr, 20));
    println!("the link went down at tick {from}");
    assert_never_stopped(&out, "five idle connections of a silent host");
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

#[test]
fn bursts_of_idle_connections_expiring_together_delay_no_remote_robot() {
    // Counts late commands of a realtime run: alone.
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-bursts");
    let (a, b) = (unique_domain("burstA"), unique_domain("burstB"));
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let out = tmp.path().join("run");
    let args = remote_args("realtime", "14", "2,3", &endpoint, &key, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    wait_joined(&a, &[2, 3]);
    // Three bursts of 300 connections that say nothing, each held past the accept timeout (2 s)
    // so that the run's host closes them all at once.
    for burst in 0..3 {
        let held: Vec<_> = (0..300).filter_map(|_| std::net::TcpStream::connect(("127.0.0.1", port)).ok()).collect();
        assert!(held.len() >= 290, "burst {burst}: {} connections", held.len());
        wait_for_ticks(&out, recorded_ticks(&out) + 55);
        drop(held);
    }
    let launched = run.wait(WATCHDOG);
    let bridged = bridge.wait(Duration::from_secs(30));
    for agent in agents {
        ok(&agent.wait(Duration::from_secs(30)), "agent");
    }
    ok(&launched, "remote run");
    ok(&bridged, "bridge B");
    assert!(launched.stderr.contains("not completed within 2 s"), "{}", tail(&launched.stderr, 20));
    assert_never_stopped(&out, "900 idle connections in three bursts");
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

#[test]
fn token_churn_on_a_hosts_own_robot_delays_no_other_hosts_robot() {
    // Counts late commands of a realtime run: alone.
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let (pb, pc) = ("0123456789abcdef-churn-b", "0123456789abcdef-churn-c");
    let users = users_file(tmp.path(), "users", &[("hostb", pb, "2"), ("hostc", pc, "3")]);
    let key_b = user_key_file(tmp.path(), "key-b", "hostb", pb);
    let (a, b) = (unique_domain("churnA"), unique_domain("churnB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let mut args = remote_args("realtime", "10", "2,3", &endpoint, &users, &out);
    let k = args.iter().position(|a| a == "--key-file").unwrap();
    args[k] = "--users".into();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge_b = start_bridge(&[], &b, &endpoint, &key_b, "hostb", &[]);
    let agent = start_agent(2, &b);
    wait_joined(&a, &[2]);
    // Host C's robot 3 comes and goes with every token (each stands in for an agent, then leaves).
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let churner = {
        let (stop, endpoint) = (stop.clone(), endpoint.clone());
        std::thread::spawn(move || churn_tokens(&endpoint, "hostc", pc, &stop, Duration::from_secs(60)))
    };
    let launched = run.wait(WATCHDOG);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let churned = churner.join().unwrap();
    let s2 = sources(&out, 2);
    let (fresh2, all) = fresh(&out, 2);
    println!("{churned} tokens churned on robot 3; robot 2 fresh on {fresh2} of {all} ticks");
    let bridged_b = bridge_b.wait(Duration::from_secs(30));
    ok(&agent.wait(Duration::from_secs(30)), "agent 2");
    // Robot 3 came and went with the tokens, so it was hardly driven: the run may say so (exit 1),
    // never of robot 2.
    assert!(matches!(launched.status.code(), Some(0 | 1)), "{}", tail(&launched.stderr, 20));
    assert!(!launched.stderr.contains("robot 2 was not driven"), "{}", tail(&launched.stderr, 20));
    ok(&bridged_b, "bridge B");
    assert!(bridged_b.stderr.contains("the run ended (stop)"), "{}", tail(&bridged_b.stderr, 20));
    assert!(churned > 1000, "the churn hardly ran: {churned} tokens");
    // At least 90 % fresh and driving at the end (beside four busy loops a few ticks are late; the
    // churn itself took every tick before: 0 of 201 fresh).
    assert!(
        fresh2 * 10 >= all * 9 && s2.last() == Some(&CommandSource::Fresh),
        "robot 2 (host B) beside {churned} tokens of host C: fresh on {fresh2} of {all} ticks: {:?}",
        not_fresh(&s2)
    );
    for d in [&a, &b] {
        assert_domain_clean(d);
    }
}
