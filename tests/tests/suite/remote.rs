//! Agents on other hosts, across real processes: two iceoryx2 domains on this machine stand for
//! two hosts, joined by the Zenoh bridge over loopback TCP (and, where permitted, over a veth pair
//! between two network namespaces the test creates). Each test has its own domains, ports and temp
//! folder, a watchdog, and asserts on the recording.

use crate::remote_support::*;
use messages::plant_to_launch::CommandSource;
use std::path::Path;
use std::process::Command;
use std::time::Duration;
use tests::*;

#[test]
fn remote_agents_give_the_local_lockstep_trajectory_bit_for_bit() {
    // Realtime, and tolerant of a late command (counted, not failed): runs beside others.
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-same");
    let local = tmp.path().join("local");
    local_lockstep(&local, "10");
    let expected = std::fs::read(local.join("poses.csv")).unwrap();
    for mode in ["lockstep", "realtime"] {
        let out = tmp.path().join(mode);
        let (launched, bridged) = remote_run(mode, "10", &out, &key);
        ok(&launched, "remote run");
        ok(&bridged, "bridge");
        assert!(bridged.stderr.contains("the run ended (stop)"), "{}", bridged.stderr);
        let s = summary(&out);
        assert_eq!(s["complete"], true);
        let late = s["late_commands"].as_u64().unwrap();
        let count = |key: &str| s[key].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum::<u64>();
        let (held, stopped) = (count("held_ticks_per_robot"), count("stopped_ticks_per_robot"));
        // The claim (docs/remote-agents.md): with no command late or missing, either mode gives the
        // local lockstep trajectory bit for bit. A loaded machine can drop a sample on the way
        // (the sensing publisher drops rather than block), in lockstep too; then the robot is
        // held, the recording says so, and the trajectory is not compared.
        if late == 0 && held == 0 && stopped == 0 {
            let got = std::fs::read(out.join("poses.csv")).unwrap();
            assert!(got == expected, "{mode}: poses.csv differs from the local lockstep run's");
        } else {
            let not_fresh: usize = (1..=3).map(|r| not_fresh(&sources(&out, r)).len()).sum();
            assert_eq!(not_fresh as u64, held + stopped, "{mode}: the summary counts what run.bin holds");
            println!("{mode}: {late} late, {held} held, {stopped} stopped on this machine; not compared");
        }
    }
}

#[test]
fn a_remote_agent_that_never_joins_is_named_and_the_run_exits_1() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-none");
    let domain = unique_domain("nojoin");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut args = remote_args("lockstep", "5", "3", &endpoint, &key, &tmp.path().join("run"));
    let t = args.iter().position(|a| a == "--join-timeout").unwrap();
    args[t + 1] = "2".into();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let f = launch(&args, &domain, WATCHDOG);
    assert_eq!(f.status.code(), Some(1), "{}", f.stderr);
    assert!(f.stderr.contains("remote agent 3 did not join within 2s"), "{}", f.stderr);
    assert!(!f.stderr.contains("agent 1") && !f.stderr.contains("agent 2"), "{}", f.stderr);
    assert_domain_clean(&domain);
    // Bad remote flags are bad input.
    let bad = launch(&["--remote", "4", "--listen", &endpoint, "--key-file", key.to_str().unwrap()], &domain, WATCHDOG);
    assert_eq!(bad.status.code(), Some(2), "{}", bad.stderr);
    assert!(bad.stderr.contains("`--remote 4`") && bad.stderr.contains("robots 1 to 3"), "{}", bad.stderr);
    assert_domain_clean(&domain);
}

#[test]
fn a_bridge_with_the_wrong_key_is_refused_and_drives_nothing() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-right");
    let wrong = key_file(tmp.path(), "wrong", "0123456789abcdef-wrong");
    let (a, b) = (unique_domain("keyA"), unique_domain("keyB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut args = remote_args("lockstep", "5", "2", &endpoint, &key, &tmp.path().join("run"));
    let t = args.iter().position(|a| a == "--join-timeout").unwrap();
    args[t + 1] = "6".into();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    std::thread::sleep(Duration::from_millis(500));
    let refused = start_bridge(&[], &b, &endpoint, &wrong, "hostb", &[]).wait(Duration::from_secs(30));
    assert_eq!(refused.status.code(), Some(1), "{}", refused.stderr);
    assert!(refused.stderr.contains("refused this bridge's handshake at its proof of the key"), "{}", refused.stderr);
    // With no bridge there is no run in domain B: the agent finds nothing to drive.
    let f = run.wait(WATCHDOG);
    assert_eq!(f.status.code(), Some(1), "{}", f.stderr);
    assert!(f.stderr.contains("remote agent 2 did not join"), "{}", f.stderr);
    assert!(!tmp.path().join("run/run.bin").exists() || sources(&tmp.path().join("run"), 2).is_empty());
    assert_domain_clean(&a);
    assert_domain_clean(&b);
    // A key file others can read is bad input.
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&wrong, std::fs::Permissions::from_mode(0o644)).unwrap();
    let open = start_bridge(&[], &b, &endpoint, &wrong, "hostb", &[]).wait(Duration::from_secs(30));
    assert_eq!(open.status.code(), Some(2), "{}", open.stderr);
    assert!(open.stderr.contains("--key-file") && open.stderr.contains("chmod 600"), "{}", open.stderr);
    assert_domain_clean(&b);
    // So is it for `launch --remote` (exit 2, as the bridge), before anything starts.
    let open_args = remote_args("lockstep", "5", "2", &endpoint, &wrong, &tmp.path().join("run2"));
    let open_args: Vec<&str> = open_args.iter().map(String::as_str).collect();
    let f = launch(&open_args, &a, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("--key-file") && f.stderr.contains("chmod 600"), "{}", f.stderr);
    assert_domain_clean(&a);
    // A key file the bridge would refuse for its contents (16 bytes, 8 characters) is refused by
    // the launcher too, before anything starts.
    let short = key_file(tmp.path(), "short", "éééééééé");
    let short_args = remote_args("lockstep", "5", "2", &endpoint, &short, &tmp.path().join("run3"));
    let short_args: Vec<&str> = short_args.iter().map(String::as_str).collect();
    let f = launch(&short_args, &a, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("at least 16 characters"), "{}", f.stderr);
    assert!(f.stderr.contains("--key-file"), "{}", f.stderr);
    assert_domain_clean(&a);
}

/// Robot 2's commands around the fault: its longest stretch without a command is held, then
/// stopped by the watchdog; after it robot 2 drives to the end. (Single late commands elsewhere
/// are possible on a loaded machine, so they are counted, not failed.)
pub(crate) fn assert_held_stopped_then_driving(dir: &Path) {
    let s2 = sources(dir, 2);
    let mut gaps: Vec<(usize, usize)> = Vec::new(); // (start, length)
    for (k, s) in s2.iter().enumerate() {
        match (gaps.last_mut(), *s != CommandSource::Fresh) {
            (Some((start, len)), true) if *start + *len == k => *len += 1,
            (_, true) => gaps.push((k, 1)),
            _ => {}
        }
    }
    let &(start, len) = gaps.iter().max_by_key(|g| g.1).expect("a tick without robot 2's command");
    let gap = &s2[start..start + len];
    assert!(gap.iter().take(2).all(|s| *s == CommandSource::Held), "held first: {gap:?}");
    assert!(gap.iter().skip(2).all(|s| *s == CommandSource::Stopped) && len > 2, "then stopped: {gap:?}");
    assert!(start + len < s2.len(), "robot 2 never drove again");
    assert!(!s2[start + len..].contains(&CommandSource::Stopped), "robot 2 stopped again after the fault");
    assert_eq!(s2.last(), Some(&CommandSource::Fresh));
    let s1 = sources(dir, 1);
    assert!(!s1.contains(&CommandSource::Stopped), "local robot 1 stopped: {:?}", not_fresh(&s1));
    let s = summary(dir);
    assert_eq!(s["complete"], true);
    assert_eq!(s["settled"], true, "{s}");
    println!("robot 2: no command for ticks {start}..{}; other late ticks: {}", start + len, gaps.len() - 1);
}

#[test]
fn a_killed_bridge_stops_its_robots_and_a_restarted_one_drives_them_again() {
    // Counts the held and stopped ticks of a realtime run (`assert_held_stopped_then_driving`):
    // under SCHED_FIFO (shared, in a clean clone's `.ci/run`, robot 2 stopped again after the fault).
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-kill");
    let (a, b) = (unique_domain("killA"), unique_domain("killB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let args = remote_args("realtime", "16", "2,3", &endpoint, &key, &tmp.path().join("run"));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    wait_joined(&a, &[2, 3]);
    std::thread::sleep(Duration::from_secs(3));
    signal(bridge.pid(), libc::SIGKILL);
    // Reaped at once (a zombie would still look alive to its agents).
    let killed = bridge.wait(Duration::from_secs(10));
    assert!(!killed.status.success());
    // Its agents see their bridge gone and leave by themselves.
    for a in agents {
        let f = a.wait(Duration::from_secs(10));
        ok(&f, "agent of the killed bridge");
    }
    std::thread::sleep(Duration::from_secs(1));
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    ok(&run.wait(WATCHDOG), "launch");
    ok(&bridge.wait(Duration::from_secs(30)), "restarted bridge");
    for a in agents {
        ok(&a.wait(Duration::from_secs(30)), "restarted agent");
    }
    assert_held_stopped_then_driving(&tmp.path().join("run"));
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

#[test]
fn a_second_agent_2_on_any_host_is_refused_naming_the_host_that_drives_it() {
    // Counts the held and stopped ticks of a realtime run: under SCHED_FIFO (shared, beside four busy
    // loops and a build, robot 2 was held and stopped).
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-dup");
    let (a, b, c) = (unique_domain("dupA"), unique_domain("dupB"), unique_domain("dupC"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let args = remote_args("realtime", "8", "2,3", &endpoint, &key, &tmp.path().join("run"));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge_b = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    wait_joined(&a, &[2, 3]);
    let pid2 = pid_of(&b, "agent", Some(2)).expect("agent 2 on host B");
    // A third host: its bridge holds robot 2's lock for host B.
    let bridge_c = start_bridge(&[], &c, &endpoint, &key, "hostc", &[]);
    std::thread::sleep(Duration::from_millis(500));
    let dup = start_agent(2, &c).wait(Duration::from_secs(30));
    assert_eq!(dup.status.code(), Some(1), "{}", dup.stderr);
    assert!(dup.stderr.contains("agent 2 is already running"), "{}", dup.stderr);
    assert!(dup.stderr.contains(&format!("pid {pid2} on host hostb")), "{}", dup.stderr);
    // And on the run's host, where the bridge stands in for it.
    let dup_a = start_agent(2, &a).wait(Duration::from_secs(30));
    assert_eq!(dup_a.status.code(), Some(1), "{}", dup_a.stderr);
    assert!(dup_a.stderr.contains(&format!("pid {pid2} on host hostb")), "{}", dup_a.stderr);
    ok(&run.wait(WATCHDOG), "launch");
    ok(&bridge_b.wait(Duration::from_secs(30)), "bridge B");
    ok(&bridge_c.wait(Duration::from_secs(30)), "bridge C");
    for a in agents {
        ok(&a.wait(Duration::from_secs(30)), "agent");
    }
    // Robot 2 was never cut off (a single late command is possible on a loaded machine).
    let s2 = sources(&tmp.path().join("run"), 2);
    assert!(!s2.contains(&CommandSource::Stopped), "robot 2 disturbed: {:?}", not_fresh(&s2));
    for d in [&a, &b, &c] {
        assert_domain_clean(d);
    }
}

#[test]
fn a_bridge_asked_to_start_an_agent_for_a_robot_driven_elsewhere_starts_none_and_exits_1() {
    // Counts the held and stopped ticks of a realtime run: under SCHED_FIFO (shared, beside four busy
    // loops and a build, robot 2 was held and stopped).
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-agent-dup");
    let (a, b, c) = (unique_domain("adupA"), unique_domain("adupB"), unique_domain("adupC"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let args = remote_args("realtime", "8", "2,3", &endpoint, &key, &tmp.path().join("run"));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge_b = start_bridge(&[], &b, &endpoint, &key, "hostb", &["--agent", "2", "--agent", "3"]);
    wait_joined(&a, &[2, 3]);
    let pid2 = pid_of(&b, "agent", Some(2)).expect("agent 2 on host B");
    // Host C's bridge is asked for robot 2 too: it starts nothing and exits at once, naming B's.
    let started = std::time::Instant::now();
    let refused = start_bridge(&[], &c, &endpoint, &key, "hostc", &["--agent", "2"]).wait(Duration::from_secs(30));
    let took = started.elapsed();
    assert_eq!(refused.status.code(), Some(1), "{}", refused.stderr);
    assert!(refused.stderr.contains("`--agent 2`: agent 2 is already running"), "{}", refused.stderr);
    assert!(refused.stderr.contains(&format!("pid {pid2} on host hostb")), "{}", refused.stderr);
    assert!(!refused.stderr.contains("started agent"), "{}", refused.stderr);
    assert!(took < Duration::from_secs(10), "refused after {took:?}");
    assert_domain_clean(&c);
    // A robot the run does not have is bad input.
    let bad = start_bridge(&[], &c, &endpoint, &key, "hostc", &["--agent", "7"]).wait(Duration::from_secs(30));
    assert_eq!(bad.status.code(), Some(2), "{}", bad.stderr);
    assert!(bad.stderr.contains("`--agent 7`: the run has robots 1 to 3"), "{}", bad.stderr);
    assert_domain_clean(&c);
    ok(&run.wait(WATCHDOG), "launch");
    ok(&bridge_b.wait(Duration::from_secs(30)), "bridge B");
    let s2 = sources(&tmp.path().join("run"), 2);
    assert!(!s2.contains(&CommandSource::Stopped), "robot 2 disturbed: {:?}", not_fresh(&s2));
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

#[test]
fn a_lost_network_stops_the_remote_robots_within_the_lease_and_they_drive_again_when_it_returns() {
    // Counts the held and stopped ticks of a realtime run (`assert_held_stopped_then_driving`):
    // under SCHED_FIFO (shared, in a clean clone's `.ci/run`, robot 2 stopped again after the fault).
    let _cpu = realtime();
    let tag = format!("{}", std::process::id() % 100_000);
    let Some(ns) = Netns::create(&tag) else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-netns");
    let (a, b) = (unique_domain("nsA"), unique_domain("nsB"));
    let endpoint = format!("tcp/{}:{}", Netns::ADDRS[0], 17447);
    let mut args: Vec<String> = ns.prefix(0).iter().map(|s| s.to_string()).collect();
    args.push(bin("launch").display().to_string());
    args.extend(remote_args("realtime", "20", "2,3", &endpoint, &key, &tmp.path().join("run")));
    args.extend(["--lease".into(), "1".into(), "--domain".into(), a.clone()]);
    let mut cmd = Command::new(&args[0]);
    cmd.args(&args[1..]);
    let run = Watched::spawn(cmd, "launch in namespace A");
    let bridge = start_bridge(&ns.prefix(1), &b, &endpoint, &key, "hostb", &["--lease", "1"]);
    let agents = [start_agent_in(&ns.prefix(1), 2, &b), start_agent_in(&ns.prefix(1), 3, &b)];
    wait_joined(&a, &[2, 3]);
    std::thread::sleep(Duration::from_secs(4));
    ns.link(&tag, false);
    std::thread::sleep(Duration::from_secs(3));
    ns.link(&tag, true);
    ok(&run.wait(WATCHDOG), "launch");
    let bridged = bridge.wait(Duration::from_secs(30));
    ok(&bridged, "bridge");
    assert!(bridged.stderr.contains("lost the run's host"), "{}", bridged.stderr);
    for a in agents {
        ok(&a.wait(Duration::from_secs(30)), "agent");
    }
    assert_held_stopped_then_driving(&tmp.path().join("run"));
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

#[test]
fn a_killed_launcher_takes_the_bridges_and_the_remote_agents_along() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-gone");
    let (a, b) = (unique_domain("goneA"), unique_domain("goneB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let mut args = remote_args("realtime", "30", "2,3", &endpoint, &key, &out);
    args.extend(["--lease".into(), "1".into()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &["--lease", "1"]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    wait_joined(&a, &[2, 3]);
    signal(run.pid(), libc::SIGKILL);
    assert!(run.wait(Duration::from_secs(10)).status.code().is_none());
    // Within the lease and 2 s: the serving bridge (told by the kernel) ends the run for the
    // joining one, which stops its agents and leaves.
    let gone = wait_until(Duration::from_secs(3), || processes_of(&a).is_empty() && processes_of(&b).is_empty());
    assert!(gone, "left running: A {:?}, B {:?}", processes_of(&a), processes_of(&b));
    let bridged = bridge.wait(Duration::from_secs(10));
    ok(&bridged, "bridge");
    // The serving bridge, whichever saw it first (its parent-death signal or its poll of the
    // launcher), names the cause: the launcher is gone.
    assert!(bridged.stderr.contains("the run ended (launcher gone)"), "{}", bridged.stderr);
    for ag in agents {
        ok(&ag.wait(Duration::from_secs(10)), "agent");
    }
    assert_domain_clean(&b);
    // The run's domain is usable again: the next launch cleans up what the dead one left.
    let next = tmp.path().join("next");
    let f = launch(
        &["--mode", "lockstep", "--duration", "2", "--quiet", "--no-plots", "--out", next.to_str().unwrap()],
        &a,
        WATCHDOG,
    );
    ok(&f, "next run");
    assert_domain_clean(&a);
}

#[test]
fn a_second_bridge_in_a_domain_is_refused_at_once_naming_the_first() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-twice");
    let domain = unique_domain("bridge2");
    let serve = |port: u16| {
        let mut cmd = Command::new(bin("bridge"));
        cmd.args(["--domain", &domain, "--listen", &format!("tcp/127.0.0.1:{port}"), "--key-file"]);
        cmd.arg(&key).args(["--serve", "2"]);
        Watched::spawn(cmd, "bridge --serve")
    };
    // The first waits for a run in the domain, holding the domain's bridge lock.
    let first = serve(free_port());
    let d = ipc::Domain::new(&domain).unwrap();
    let up = wait_until(Duration::from_secs(20), || {
        ipc::list_nodes(&d).unwrap_or_default().iter().any(|n| n.alive && n.pid == first.pid())
    });
    assert!(up, "the first bridge never showed up");
    let started = std::time::Instant::now();
    let second = serve(free_port()).wait(Duration::from_secs(30));
    assert!(started.elapsed() < Duration::from_secs(5), "refused after {:?}", started.elapsed());
    assert_eq!(second.status.code(), Some(1), "{}", second.stderr);
    let said = format!("a bridge is already running in domain `{domain}` (pid {} on host ", first.pid());
    assert!(second.stderr.contains(&said), "{}", second.stderr);
    signal(first.pid(), libc::SIGTERM);
    let f = first.wait(Duration::from_secs(30));
    assert!(f.stderr.contains("no run is live"), "{}", f.stderr);
    // Alone in its domain, it leaves nothing behind.
    assert_domain_clean(&domain);
}

#[test]
fn a_bridge_starts_its_hosts_agents_restarts_a_killed_one_and_brings_them_back_after_its_own_restart() {
    // The Python environment is made (or found) before the lock: its installs need no quiet machine.
    let python_exe = venv_python();
    // Counts the held and stopped ticks of a realtime run: under SCHED_FIFO (shared, beside four busy
    // loops and a build, robot 2 was held and stopped).
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-agents");
    let (a, b) = (unique_domain("bagA"), unique_domain("bagB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let args = remote_args("realtime", "20", "2,3", &endpoint, &key, &out);
    let mut args: Vec<&str> = args.iter().map(String::as_str).collect();
    args.extend(["--restart-backoff", "0"]);
    let run = start_launch(&args, &a);
    // Host B: one command brings up its robots, ours for robot 2 and a Python program for 3.
    let python = format!("3={} {}", python_exe.display(), repo_root().join("examples/python/paper_agent.py").display());
    let extra = ["--agent", "2", "--agent", python.as_str()];
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &extra);
    wait_joined(&a, &[2, 3]);
    // An agent killed on host B is restarted by its bridge (the run's policy, back-off 0).
    let first = pid_of(&b, "agent", Some(2)).expect("agent 2 runs on host B");
    signal(first, libc::SIGKILL);
    let restarted = wait_until(Duration::from_secs(20), || pid_of(&b, "agent", Some(2)).is_some_and(|p| p != first));
    assert!(restarted, "the bridge did not restart agent 2");
    std::thread::sleep(Duration::from_secs(2));
    // The bridge killed and started again with the same command: its agents come back with it.
    signal(bridge.pid(), libc::SIGKILL);
    assert!(!bridge.wait(Duration::from_secs(10)).status.success());
    assert!(
        wait_until(Duration::from_secs(10), || processes_of(&b).is_empty()),
        "host B's agents outlived their bridge"
    );
    std::thread::sleep(Duration::from_secs(1));
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &extra);
    ok(&run.wait(WATCHDOG), "launch");
    let bridged = bridge.wait(Duration::from_secs(30));
    ok(&bridged, "restarted bridge");
    assert!(
        bridged.stderr.contains("started agent 2") && bridged.stderr.contains("started agent 3"),
        "{}",
        bridged.stderr
    );
    assert!(wait_until(Duration::from_secs(10), || processes_of(&b).is_empty()), "host B's agents left running");
    assert_held_stopped_then_driving(&out);
    let s3 = sources(&out, 3);
    assert_eq!(s3.last(), Some(&CommandSource::Fresh), "robot 3 (Python, on host B) drives at the end");
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

/// `bridge --connect` with its own --join-timeout.
pub(crate) fn connect_bridge(domain: &str, endpoint: &str, key: &Path, join_timeout: &str) -> Watched {
    let mut cmd = Command::new(bin("bridge"));
    cmd.args(["--domain", domain, "--connect", endpoint, "--key-file"]).arg(key);
    cmd.args(["--host", "hostb", "--join-timeout", join_timeout]);
    Watched::spawn(cmd, &format!("bridge --domain {domain}"))
}

#[test]
fn a_listener_that_never_completes_the_handshake_is_named_not_taken_for_a_refused_key() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-silent");
    for close_at_once in [false, true] {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        listener.set_nonblocking(true).unwrap();
        let endpoint = format!("tcp/{}", listener.local_addr().unwrap());
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let server = {
            let stop = stop.clone();
            // Takes connections and says nothing (holding them, or closing them at once): at most
            // 500 of them, for at most 30 s.
            std::thread::spawn(move || {
                let (start, mut held) = (std::time::Instant::now(), Vec::new());
                while !stop.load(std::sync::atomic::Ordering::Relaxed)
                    && start.elapsed() < Duration::from_secs(30)
                    && held.len() < 500
                {
                    match listener.accept() {
                        Ok((s, _)) if !close_at_once => held.push(s),
                        Ok(_) => {}
                        Err(_) => std::thread::sleep(Duration::from_millis(10)),
                    }
                }
            })
        };
        let domain = unique_domain("silent");
        let f = connect_bridge(&domain, &endpoint, &key, "3").wait(Duration::from_secs(30));
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        server.join().unwrap();
        assert_eq!(f.status.code(), Some(1), "{}", f.stderr);
        assert!(f.stderr.contains("did not complete the handshake within 3 s"), "{close_at_once}: {}", f.stderr);
        assert!(!f.stderr.contains("refused this bridge's handshake at its proof of the key"), "{}", f.stderr);
        assert_domain_clean(&domain);
    }
}

/// Holds `count` idle TCP connections to `addr`, renewing each one the far end closes, until
/// `stop` or `limit`, at most `count * 40` connections in all; counts them in `opened`.
pub(crate) fn hold_idle_connections(
    addr: &str,
    count: usize,
    stop: &std::sync::atomic::AtomicBool,
    limit: Duration,
    opened_total: &std::sync::atomic::AtomicUsize,
) {
    use std::io::Read;
    let start = std::time::Instant::now();
    let connect = || {
        let s = std::net::TcpStream::connect(addr).ok()?;
        s.set_nonblocking(true).ok()?;
        Some(s)
    };
    let mut held: Vec<Option<std::net::TcpStream>> = (0..count).map(|_| connect()).collect();
    let mut opened = count;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) && start.elapsed() < limit && opened < count * 40 {
        for slot in held.iter_mut() {
            let mut buf = [0u8; 256];
            let closed = match slot {
                None => true,
                Some(s) => match s.read(&mut buf) {
                    Ok(0) => true,
                    Ok(_) => false,
                    Err(e) => e.kind() != std::io::ErrorKind::WouldBlock,
                },
            };
            if closed {
                *slot = connect();
                opened += 1;
            }
        }
        opened_total.store(opened, std::sync::atomic::Ordering::Relaxed);
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn sigcont_and_a_pause_do_not_end_a_joined_bridge() {
    // Realtime, and the launcher's exit 0 means the formation settled in its 8 s: beside four
    // busy loops and slower (opt-level 0) binaries, 190 commands came late and it did not.
    // The signals come from this test's thread, on the normal scheduler.
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let key = key_file(tmp.path(), "key", "0123456789abcdef-sigcont");
    let (a, b) = (unique_domain("contA"), unique_domain("contB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let args = remote_args("realtime", "8", "2,3", &endpoint, &key, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge = start_bridge(&[], &b, &endpoint, &key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    wait_joined(&a, &[2, 3]);
    // SIGCONT alone (iceoryx2 catches it and cuts the bridge's waits short), three times; then
    // a pause of 10 recorded ticks and its SIGCONT.
    for _ in 0..3 {
        signal(bridge.pid(), libc::SIGCONT);
        wait_for_ticks(&out, recorded_ticks(&out) + 2);
    }
    signal(bridge.pid(), libc::SIGSTOP);
    wait_for_ticks(&out, recorded_ticks(&out) + 10);
    signal(bridge.pid(), libc::SIGCONT);
    ok(&run.wait(WATCHDOG), "launch");
    let bridged = bridge.wait(Duration::from_secs(30));
    ok(&bridged, "bridge");
    // It ended with the run, not on a signal.
    assert!(bridged.stderr.contains("the run ended (stop)"), "{}", tail(&bridged.stderr, 20));
    for ag in agents {
        ok(&ag.wait(Duration::from_secs(30)), "agent");
    }
    // Robot 2 drove again after the pause, to the end.
    assert_eq!(sources(&out, 2).last(), Some(&CommandSource::Fresh));
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}
