//! The tests of `remote` that hold `realtime()` or `exclusive()` (see `alone`): bench_remote_quick_reports_the_bridge_beside_the_local_cycle, a_key_holder_can_neither_drive_stop_wedge_nor_end_another_hosts_robot, hosts_of_one_name_all_join_and_drive, idle_connections_and_password_guesses_keep_no_bridge_out_and_are_logged.

use crate::remote_support::*;
use messages::plant_to_launch::CommandSource;
use std::process::Command;
use std::time::Duration;
use tests::*;
#[allow(unused_imports)]
use crate::remote::*;

#[test]
fn bench_remote_quick_reports_the_bridge_beside_the_local_cycle() {
    let _cpu = exclusive();
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(bin("launch"));
    cmd.args(["bench", "--remote", "--quick", "--out"]).arg(tmp.path());
    let f = Watched::spawn(cmd, "launch bench --remote --quick").wait(WATCHDOG);
    ok(&f, "bench --remote");
    println!("{}", f.stdout);
    for row in ["local", "remote (2 bridges)", "plant → agent", "agent → plant", "late commands: remote"] {
        assert!(f.stdout.contains(row), "no `{row}` in\n{}", f.stdout);
    }
    let text = std::fs::read_to_string(tmp.path().join("bench-remote.json")).unwrap();
    let j: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(j["cycle_remote"]["samples"], 600, "{j}");
    assert!(j["cycle_remote"]["p50_us"].as_f64().unwrap() > 0.0);
    assert!(j["realtime_ticks"].as_u64().unwrap() > 0);
    assert!(!tmp.path().join("bench-key").exists(), "the bench's key file was left behind");
    // The bench's domains are `rbench<its pid>-…`; only this test runs it.
    let left: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("iox2_rbench"))
        .map(|e| e.path())
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_key_holder_can_neither_drive_stop_wedge_nor_end_another_hosts_robot() {
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let password = "0123456789abcdef-hostile";
    let key = key_file(tmp.path(), "key", password);
    let local = tmp.path().join("local");
    local_lockstep(&local, "8");
    let (a, b) = (unique_domain("hostileA"), unique_domain("hostileB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let args = remote_args("lockstep", "8", "2", &endpoint, &key, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    // The hostile client joins first: its run queryable and its token for robot 2 are there
    // before host B's bridge asks for the run and announces agent 2.
    let session = (0..100).find_map(|_| {
        std::thread::sleep(Duration::from_millis(200));
        hostile::open(&endpoint, password)
    });
    let session = session.expect("the hostile client (with the key) connects");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let attacker = {
        let stop = stop.clone();
        std::thread::spawn(move || hostile::attack(session, &stop, Duration::from_secs(90)))
    };
    std::thread::sleep(Duration::from_millis(500));
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agent = start_agent(2, &b);
    let launched = run.wait(WATCHDOG);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let report = attacker.join().unwrap();
    let bridged = bridge.wait(Duration::from_secs(30));
    let agent = agent.wait(Duration::from_secs(30));
    println!("hostile: {report:?}\nbridge B:\n{}", bridged.stderr);
    ok(&launched, "remote run");
    ok(&bridged, "bridge B");
    ok(&agent, "agent 2");
    // The end the hostile published did not end B's bridge: the run's own end did.
    assert!(bridged.stderr.contains("the run ended (stop)"), "{}", bridged.stderr);
    assert!(report.victim.is_some(), "the hostile never saw B's token: {report:?}");
    assert!(report.attacks >= 20, "the hostile hardly attacked: {report:?}");
    // Its commands, its token without a bind, were refused, saying so.
    assert!(launched.stderr.contains("refused a command from host hostb"), "{}", launched.stderr);
    assert!(launched.stderr.contains("refused agent 2's token"), "{}", launched.stderr);
    // Agent 2 of host B drove every tick, and only it: the trajectory is the local one bit for bit
    // (one hostile command taken, or one forged stop, would change it).
    let s2 = sources(&out, 2);
    assert!(s2.iter().all(|s| *s == CommandSource::Fresh), "robot 2: {:?}", not_fresh(&s2));
    let rec = launch::run_folder::recording::read_recording(&out.join("run.bin")).unwrap();
    assert!(rec.frames.iter().all(|f| f.robots[1].applied.left_mps != hostile::MARKER));
    let got = std::fs::read(out.join("poses.csv")).unwrap();
    assert!(got == std::fs::read(local.join("poses.csv")).unwrap(), "poses.csv differs from the local run's");
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

#[test]
fn hosts_of_one_name_all_join_and_drive() {
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-onename");
    let (a, b, c) = (unique_domain("nameA"), unique_domain("nameB"), unique_domain("nameC"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let args = remote_args("lockstep", "4", "2,3", &endpoint, &key, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    // Robots built from one image: B and C carry the run's host's name too.
    let name = this_host();
    let bridge_b = start_bridge(&[], &b, &endpoint, &key, &name, &[]);
    let bridge_c = start_bridge(&[], &c, &endpoint, &key, &name, &[]);
    let agents = [start_agent(2, &b), start_agent(3, &c)];
    let launched = run.wait(WATCHDOG);
    ok(&launched, "remote run");
    ok(&bridge_b.wait(Duration::from_secs(30)), "bridge B");
    ok(&bridge_c.wait(Duration::from_secs(30)), "bridge C");
    for ag in agents {
        ok(&ag.wait(Duration::from_secs(30)), "agent");
    }
    for robot in [2, 3] {
        let s = sources(&out, robot);
        assert!(!s.is_empty() && s.iter().all(|s| *s == CommandSource::Fresh), "robot {robot}: {:?}", not_fresh(&s));
    }
    for d in [&a, &b, &c] {
        assert_domain_clean(d);
    }
}

#[test]
fn idle_connections_and_password_guesses_keep_no_bridge_out_and_are_logged() {
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let password = "0123456789abcdef-flood";
    let key = key_file(tmp.path(), "key", password);
    let (a, b) = (unique_domain("floodA"), unique_domain("floodB"));
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let out = tmp.path().join("run");
    let mut args = remote_args("lockstep", "3", "2", &endpoint, &key, &out);
    let t = args.iter().position(|a| a == "--join-timeout").unwrap();
    args[t + 1] = "40".into();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let listening = wait_until(Duration::from_secs(20), || std::net::TcpStream::connect(("127.0.0.1", port)).is_ok());
    assert!(listening, "the run's bridge never listened");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    // 150 idle connections, each renewed when the run's host drops it (Zenoh's old limit was 100
    // pending handshakes, each held 10 s).
    let opened = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let idle = {
        let (stop, addr, opened) = (stop.clone(), format!("127.0.0.1:{port}"), opened.clone());
        std::thread::spawn(move || hold_idle_connections(&addr, 150, &stop, Duration::from_secs(60), &opened))
    };
    // And 30 handshakes with a wrong password.
    let guesses = (0..30).filter(|_| hostile::open(&endpoint, "0123456789abcdef-guess").is_some()).count();
    assert_eq!(guesses, 0, "a wrong password was let in");
    // The joining bridge comes while the idle connections are renewed: once the run's host has
    // dropped some (each idle one is held no longer than its accept timeout).
    let renewed = wait_until(Duration::from_secs(20), || opened.load(std::sync::atomic::Ordering::Relaxed) > 150);
    assert!(renewed, "the run's host never dropped an idle connection");
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agent = start_agent(2, &b);
    let launched = run.wait(WATCHDOG);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    idle.join().unwrap();
    let opened = opened.load(std::sync::atomic::Ordering::Relaxed);
    let bridged = bridge.wait(Duration::from_secs(30));
    println!("{opened} idle connections opened\nlaunch:\n{}\nbridge:\n{}", launched.stderr, bridged.stderr);
    ok(&launched, "remote run under a flood");
    ok(&bridged, "bridge B under a flood");
    ok(&agent.wait(Duration::from_secs(30)), "agent 2");
    // The failed handshakes are logged, by why, rate-limited (one line per 10 s at most).
    let lines: Vec<&str> = launched.stderr.lines().filter(|l| l.contains("failed handshake(s)")).collect();
    assert!(!lines.is_empty() && lines.len() <= 4, "{lines:?}");
    let all = lines.join("\n");
    assert!(all.contains("with a wrong key"), "{all}");
    assert!(all.contains("not completed within 2 s"), "{all}");
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}
