//! The tests of `remote_users` that hold `realtime()` or `exclusive()` (see `alone`): with_a_users_file_each_host_drives_its_own_robots_and_a_key_holder_cannot_touch_another_hosts.

use crate::remote_support::*;
use messages::plant_to_launch::CommandSource;
use std::time::Duration;
use tests::*;
#[allow(unused_imports)]
use crate::remote_users::*;

#[test]
fn with_a_users_file_each_host_drives_its_own_robots_and_a_key_holder_cannot_touch_another_hosts() {
    let _cpu = realtime();
    let tmp = tempfile::tempdir().unwrap();
    let users = users_file(tmp.path(), "users", &[("hostb", PB, "2"), ("hostc", PC, "3")]);
    let (key_b, key_c) =
        (user_key_file(tmp.path(), "key-b", "hostb", PB), user_key_file(tmp.path(), "key-c", "hostc", PC));
    let stranger = user_key_file(tmp.path(), "key-d", "hostd", "0123456789abcdef-users-d");
    let local = tmp.path().join("local");
    local_lockstep(&local, "8");
    let (a, b, c) = (unique_domain("usersA"), unique_domain("usersB"), unique_domain("usersC"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = tmp.path().join("run");
    let mut args = remote_args("lockstep", "8", "2,3", &endpoint, &users, &out);
    let k = args.iter().position(|a| a == "--key-file").unwrap();
    args[k] = "--users".into();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    // C's key holder connects first: its run queryable, its token for robot 2 and its owner
    // token are declared before host B's bridge asks for the run and announces agent 2.
    let session = (0..100).find_map(|_| {
        std::thread::sleep(Duration::from_millis(200));
        hostile::open_as(&endpoint, "hostc", PC)
    });
    let session = session.expect("C's key holder connects");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let attacker = {
        let stop = stop.clone();
        std::thread::spawn(move || hostile::blind(session, &stop, Duration::from_secs(90)))
    };
    // A host the users file does not name is refused at the handshake.
    let d = unique_domain("usersD");
    let refused = start_bridge(&[], &d, &endpoint, &stranger, "hostd", &[]).wait(Duration::from_secs(30));
    assert_eq!(refused.status.code(), Some(1), "{}", refused.stderr);
    assert!(refused.stderr.contains("refused this bridge's handshake at its proof of the key"), "{}", refused.stderr);
    assert_domain_clean(&d);
    let bridge_b = start_bridge(&[], &b, &endpoint, &key_b, "hostb", &[]);
    let bridge_c = start_bridge(&[], &c, &endpoint, &key_c, "hostc", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &c)];
    let launched = run.wait(WATCHDOG);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let report = attacker.join().unwrap();
    let (bridged_b, bridged_c) = (bridge_b.wait(Duration::from_secs(30)), bridge_c.wait(Duration::from_secs(30)));
    for agent in agents {
        ok(&agent.wait(Duration::from_secs(30)), "agent");
    }
    println!("hostile: {report:?}\nlaunch:\n{}\nbridge B:\n{}", launched.stderr, bridged_b.stderr);
    ok(&launched, "remote run");
    ok(&bridged_b, "bridge B");
    ok(&bridged_c, "bridge C");
    // The run's own end ended both bridges, not the forged one.
    for bridged in [&bridged_b, &bridged_c] {
        assert!(bridged.stderr.contains("the run ended (stop)"), "{}", bridged.stderr);
    }
    assert!(report.victim.is_some(), "the run's host never showed robot 2's owner: {report:?}");
    assert!(report.attacks >= 20, "the hostile hardly attacked: {report:?}");
    // It read its own robot's sensing, never robot 2's: what goes to a host is its robots'.
    assert_eq!(report.sensing_seen[0], 0, "C's key holder read robot 2's sensing: {report:?}");
    assert!(report.sensing_seen[1] > 0, "C's key holder saw no sensing at all (the link was down?): {report:?}");
    // Zenoh's access control dropped its token and commands for robot 2 before the serving bridge
    // saw them: nothing of it had to be refused there.
    assert!(!launched.stderr.contains("refused agent 2's token"), "{}", launched.stderr);
    assert!(!launched.stderr.contains("refused a command"), "{}", launched.stderr);
    // B's agent 2 and C's agent 3 drove every tick, and only they: the local trajectory bit for bit.
    for robot in [2, 3] {
        let s = sources(&out, robot);
        assert!(!s.is_empty() && s.iter().all(|s| *s == CommandSource::Fresh), "robot {robot}: {:?}", not_fresh(&s));
    }
    let rec = launch::run_folder::recording::read_recording(&out.join("run.bin")).unwrap();
    assert!(rec.frames.iter().all(|f| f.robots[1].applied.left_mps != hostile::MARKER));
    let got = std::fs::read(out.join("poses.csv")).unwrap();
    assert!(got == std::fs::read(local.join("poses.csv")).unwrap(), "poses.csv differs from the local run's");
    for d in [&a, &b, &c] {
        assert_domain_clean(d);
    }
    // No dictionary of the users' passwords is left in the temporary folder.
    let left: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(".formation-users-"))
        .filter_map(|e| std::fs::read_to_string(e.path()).ok())
        .filter(|text| text.contains(PB))
        .collect();
    assert!(left.is_empty(), "a dictionary of this run's users was left behind");
}
