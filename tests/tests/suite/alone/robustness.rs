//! The tests of `robustness` that hold `realtime()` or `exclusive()` (see `alone`): a_paused_agent_continues_and_its_robot_is_fresh_again_within_2_ticks, a_paused_plant_resumes_the_run_where_it_was, a_paused_launcher_runs_the_ticks_it_owes_and_counts_its_overruns, an_agent_stopped_for_good_is_killed_as_hung_and_restarted.

use ipc::monotonic_ns;
use launch::run_folder::recording::Event;
use messages::plant_to_launch::CommandSource;
use tests::*;
#[allow(unused_imports)]
use crate::robustness::*;

#[test]
fn a_paused_agent_continues_and_its_robot_is_fresh_again_within_2_ticks() {
    let _cpu = realtime();
    let domain = unique_domain("pauseagent");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(&["--duration", "8", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
    wait_for_live_run(&domain);
    let pid2 = pid_of(&domain, "agent", Some(2)).unwrap();
    let stopped = Stopped::new(pid2, &domain);
    std::thread::sleep(PAUSE);
    let continued_ns = monotonic_ns();
    drop(stopped);
    let f = run.wait(WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);

    let rec = recording(tmp.path());
    assert_complete(&rec);
    let s2 = sources(&rec, 2);
    let gap_start = s2.iter().position(|s| *s != CommandSource::Fresh).expect("robot 2 missed ticks while paused");
    let back = gap_start + s2[gap_start..].iter().position(|s| *s == CommandSource::Fresh).expect("robot 2 back");
    // Held for hold_ticks, then stopped by the watchdog, for about the pause.
    assert_eq!(&s2[gap_start..gap_start + 2], &[CommandSource::Held, CommandSource::Held]);
    assert!(s2[gap_start + 2..back].iter().all(|s| *s == CommandSource::Stopped), "{:?}", &s2[gap_start..back]);
    assert!(back - gap_start >= 20, "paused 1.5 s but missed only {} ticks", back - gap_start);
    let k_c = first_tick_after(&rec, continued_ns);
    assert!(back <= k_c + 2, "continued before tick {k_c}, first command at tick {back}");
    assert!(s2[back..].iter().all(|s| *s == CommandSource::Fresh));
    for r in [1, 3] {
        assert!(sources(&rec, r).iter().all(|s| *s == CommandSource::Fresh), "robot {r}");
    }
    // The same process all along: no exit, no restart, no hang.
    assert!(events(&rec).is_empty(), "{:?}", events(&rec));
    let s = summary(tmp.path());
    assert_eq!(s["restarts"], serde_json::json!([0, 0, 0]));
    assert_eq!(s["agent_exits"], serde_json::json!([0, 0, 0]));
    assert_eq!(s["hangs"], serde_json::json!([0, 0, 0]));
}

#[test]
fn a_paused_plant_resumes_the_run_where_it_was() {
    let _cpu = realtime();
    let domain = unique_domain("pauseplant");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(&["--duration", "6", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
    wait_for_live_run(&domain);
    let stopped = Stopped::new(pid_of(&domain, "plant", None).unwrap(), &domain);
    std::thread::sleep(PAUSE);
    drop(stopped);
    let f = run.wait(WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);

    let rec = recording(tmp.path());
    assert_complete(&rec);
    let s = summary(tmp.path());
    // The launcher waited for the paused plant, then ran the ticks it owed at once.
    let overruns = s["overruns"].as_u64().unwrap();
    assert!((20..=40).contains(&overruns), "overruns {overruns}");
    // Neither the plant's pause nor the catching up cost any robot a command.
    assert_eq!(s["late_commands"], 0, "{s}");
    assert_eq!(s["hangs"], serde_json::json!([0, 0, 0]));
    assert_eq!(s["restarts"], serde_json::json!([0, 0, 0]));
}

#[test]
fn a_paused_launcher_runs_the_ticks_it_owes_and_counts_its_overruns() {
    let _cpu = realtime();
    let domain = unique_domain("pauselaunch");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(&["--duration", "6", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
    wait_for_live_run(&domain);
    let stopped = Stopped::new(run.pid(), &domain);
    std::thread::sleep(PAUSE);
    let continued_ns = monotonic_ns();
    drop(stopped);
    let f = run.wait(WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);

    let rec = recording(tmp.path());
    assert_complete(&rec);
    // Every tick k still at t_k = k·dt on the absolute schedule t_0 + k·dt.
    let t0 = rec.frames[0].timing.scheduled_ns;
    for (k, fr) in rec.frames.iter().enumerate() {
        assert_eq!(fr.timing.scheduled_ns, t0 + k as u64 * 50_000_000, "tick {k}");
        assert!((fr.time_s - k as f64 * 0.05).abs() < 1e-9, "tick {k}");
    }
    // The ticks owed started late, at once after the pause; how late is recorded.
    let late: Vec<u64> =
        rec.frames.iter().map(|f| f.timing.tick_sent_ns.saturating_sub(f.timing.scheduled_ns)).collect();
    let worst = *late.iter().max().unwrap();
    assert!(worst >= 1_300_000_000, "the latest tick started {worst} ns late");
    let owed = late.iter().filter(|l| **l >= 50_000_000).count() as u64;
    let s = summary(tmp.path());
    assert_eq!(s["overruns"].as_u64().unwrap(), owed);
    assert!((20..=40).contains(&owed), "overruns {owed}");
    // Once caught up, the ticks are on time again.
    let k_c = first_tick_after(&rec, continued_ns + 500_000_000);
    assert!(late[k_c..].iter().all(|l| *l < 50_000_000));
    assert_eq!(s["late_commands"], 0, "{s}");
    assert_eq!(s["hangs"], serde_json::json!([0, 0, 0]));
}

#[test]
fn an_agent_stopped_for_good_is_killed_as_hung_and_restarted() {
    let _cpu = realtime();
    let domain = unique_domain("hang");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(&["--duration", "8", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
    wait_for_live_run(&domain);
    let pid2 = pid_of(&domain, "agent", Some(2)).unwrap();
    // Never continued by the test (the guard continues it only if the test fails first).
    let _stopped = Stopped::new(pid2, &domain);
    let f = run.wait(WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    let line = format!("agent 2 (pid {pid2}) answered nothing for ");
    assert!(f.stderr.contains(&line) && f.stderr.contains("s: killed as hung"), "{}", f.stderr);

    let rec = recording(tmp.path());
    assert_complete(&rec);
    let ev = events(&rec);
    let hung = ev.iter().find(|(_, e)| matches!(e, Event::AgentHung { robot: 2, .. })).expect("hang recorded");
    let Event::AgentHung { pid, silent_ms, .. } = hung.1 else { unreachable!() };
    assert_eq!(pid, pid2);
    assert!(silent_ms >= 2000, "killed after {silent_ms} ms");
    let s2 = sources(&rec, 2);
    let last_fresh = s2[..hung.0 as usize].iter().rposition(|s| *s == CommandSource::Fresh).unwrap();
    let silent_ticks = hung.0 as usize - last_fresh;
    assert!((40..=45).contains(&silent_ticks), "killed {silent_ticks} ticks after its last command");
    assert!(ev.iter().any(|(k, e)| *k >= hung.0
        && matches!(e, Event::AgentExited { robot: 2, clean: false, status } if status.contains("SIGKILL"))));
    assert!(ev.iter().any(|(k, e)| *k >= hung.0 && matches!(e, Event::AgentRestarted { robot: 2, attempt: 1, .. })));
    assert_eq!(*s2.last().unwrap(), CommandSource::Fresh, "robot 2 drives again");
    let s = summary(tmp.path());
    assert_eq!(s["hangs"], serde_json::json!([0, 1, 0]));
    assert_eq!(s["restarts"], serde_json::json!([0, 1, 0]));
    assert_eq!(s["agent_exits"], serde_json::json!([0, 1, 0]));
}
