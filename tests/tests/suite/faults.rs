//! Faults across real processes: agents killed and restarted (by the launcher or by hand), a kill
//! storm, kills on consecutive ticks, an agent given up, duplicate and unknown agents, a second
//! plant, a lone agent or plant, a killed launcher, a killed plant, SIGINT, SIGTERM and SIGHUP.
//! Each test has its own domain and temp folder and a watchdog, and asserts on the recording.

use launch::run_folder::recording::{Event, Recording, read_recording};
use messages::plant_to_launch::CommandSource;
use std::path::Path;
use std::time::{Duration, Instant};
use tests::*;

pub(crate) const WATCHDOG: Duration = Duration::from_secs(120);
/// How long the launcher may take to end a run on a signal or a dead plant: docs/supervision.md
/// gives the bound; a quiet machine takes about 0.15 s.
pub(crate) const STOP_BOUND: Duration = Duration::from_secs(5);

pub(crate) fn recording(dir: &Path) -> Recording {
    read_recording(&dir.join("run.bin")).expect("run.bin reads")
}

pub(crate) fn assert_every_tick_once(rec: &Recording) {
    let expected = rec.header.scenario.last_tick(rec.header.duration_s) + 1;
    assert_eq!(rec.frames.len() as u64, expected, "frames recorded");
    assert!(rec.frames.iter().enumerate().all(|(k, f)| f.tick == k as u64), "ticks out of order");
}

/// (tick, event) for every supervision event of the run.
pub(crate) fn events(rec: &Recording) -> Vec<(u64, Event)> {
    rec.frames.iter().flat_map(|f| f.events.iter().map(move |e| (f.tick, e.clone()))).collect()
}

pub(crate) fn sources(rec: &Recording, robot: usize) -> Vec<CommandSource> {
    rec.frames.iter().map(|f| f.robots[robot - 1].source()).collect()
}

pub(crate) fn ok(f: &Finished) {
    assert!(f.status.success(), "launch failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
}

pub(crate) fn kill_agent_2_and_check(mode: &str, duration: &str, kill_tick: u64) {
    let _cpu = realtime();
    let domain = unique_domain(&format!("kill{mode}"));
    let tmp = tempfile::tempdir().unwrap();
    let kill = format!("2@{kill_tick}");
    let mut args =
        vec!["--mode", mode, "--duration", duration, "--kill", &kill, "--quiet", "--out", tmp.path().to_str().unwrap()];
    // Lockstep counts the back-off in ticks and awaits the restarted agent: 2 s (40 ticks) of
    // robot 2 standing still disturb the formation, which then settles again, the same way on
    // every machine.
    if mode == "lockstep" {
        args.extend(["--restart-backoff", "2"]);
    }
    let f = launch(&args, &domain, WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    let rec = recording(tmp.path());
    assert_every_tick_once(&rec);
    let ev = events(&rec);
    assert!(ev.iter().any(|(k, e)| *k == kill_tick && matches!(e, Event::AgentKilled { robot: 2, .. })), "{ev:?}");
    let exited = ev.iter().find(|(_, e)| matches!(e, Event::AgentExited { robot: 2, .. })).expect("exit recorded");
    assert!(
        matches!(&exited.1, Event::AgentExited { status, clean: false, .. } if status.contains("SIGKILL")),
        "{exited:?}"
    );
    let restarted = ev.iter().find(|(_, e)| matches!(e, Event::AgentRestarted { robot: 2, attempt: 1, .. }));
    let restart_tick = restarted.expect("restart recorded").0;
    assert!(restart_tick > kill_tick);
    // Robot 2 goes without commands for a while (held, then maybe stopped), then drives again.
    let s2 = sources(&rec, 2);
    // Realtime under load: a late command is held and counted, not failed; never stopped.
    let mostly_fresh = |s: &[CommandSource]| {
        let fresh = s.iter().filter(|s| **s == CommandSource::Fresh).count();
        !s.contains(&CommandSource::Stopped) && 10 * fresh >= 9 * s.len()
    };
    assert!(mostly_fresh(&s2[..kill_tick as usize]), "{:?}", &s2[..kill_tick as usize]);
    let gap: Vec<_> = s2[kill_tick as usize..].iter().take_while(|s| **s != CommandSource::Fresh).collect();
    assert!(!gap.is_empty(), "no tick without a command after the kill");
    assert!(gap.iter().take(2).all(|s| **s == CommandSource::Held), "held first: {gap:?}");
    assert!(gap.iter().skip(2).all(|s| **s == CommandSource::Stopped), "then stopped: {gap:?}");
    assert_eq!(*s2.last().unwrap(), CommandSource::Fresh, "robot 2 drives again by the end: {s2:?}\n{}", f.stderr);
    assert!(mostly_fresh(&sources(&rec, 1)), "robot 1: {:?}", sources(&rec, 1));
    let s = summary(tmp.path());
    assert_eq!(s["restarts"], serde_json::json!([0, 1, 0]));
    assert_eq!(s["agent_exits"], serde_json::json!([0, 1, 0]));
    let held = s2.iter().filter(|s| **s == CommandSource::Held).count() as u64;
    assert_eq!(s["held_ticks_per_robot"][1].as_u64().unwrap(), held, "the summary counts what run.bin holds");
    assert!(held >= gap.len().min(2) as u64);
    assert_eq!(s["settled"], true, "{s}");
    let settle = s["settling_time_s"].as_f64().unwrap();
    assert!(settle > rec.frames[kill_tick as usize].time_s, "settled at {settle}, before the kill");
    assert!(s["final_max_error_m"].as_f64().unwrap() < 0.05);
}

#[test]
fn a_kill_storm_never_stalls_the_run() {
    // Lockstep: no deadline to miss, so it runs beside others.
    let _cpu = shared_cpu();
    let domain = unique_domain("storm");
    let tmp = tempfile::tempdir().unwrap();
    // 20 kills of seeded-random agents, 100 to 150 ticks apart.
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 33) as u32
    };
    let kills: Vec<String> =
        (1..=20).map(|i| format!("{}@{}", next() % 3 + 1, 100 * i + (next() % 50) as u64)).collect();
    // A back-off of 1 s: 20 ticks in lockstep (each kill disturbs the formation), well inside the
    // 100 to 150 ticks between kills.
    let mut args = vec!["--mode", "lockstep", "--duration", "250", "--restart-backoff", "1", "--max-restarts", "25"];
    args.extend(["--quiet", "--out", tmp.path().to_str().unwrap()]);
    for k in &kills {
        args.extend(["--kill", k.as_str()]);
    }
    let f = launch(&args, &domain, WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    let rec = recording(tmp.path());
    assert_every_tick_once(&rec);
    let ev = events(&rec);
    let killed: Vec<u64> = ev.iter().filter(|(_, e)| matches!(e, Event::AgentKilled { .. })).map(|(k, _)| *k).collect();
    assert_eq!(killed.len(), 20, "kills delivered: {killed:?}\n{}", f.stderr);
    let restarts = ev.iter().filter(|(_, e)| matches!(e, Event::AgentRestarted { .. })).count();
    assert_eq!(restarts, 20);
    let s = summary(tmp.path());
    assert_eq!(s["restarts"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum::<u64>(), 20);
    assert_eq!(s["settled"], true, "{s}");
    let last_kill_time = rec.frames[*killed.last().unwrap() as usize].time_s;
    assert!(s["settling_time_s"].as_f64().unwrap() > last_kill_time);
    for r in 1..=3 {
        assert_eq!(*sources(&rec, r).last().unwrap(), CommandSource::Fresh, "robot {r}");
    }
}

#[test]
fn restart_never_then_the_agent_started_by_hand_rejoins() {
    // Tolerant of a late command (most ticks fresh, margins of seconds): runs beside others.
    let _cpu = shared_cpu();
    let domain = unique_domain("byhand");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(
        &["--restart", "never", "--duration", "14", "--quiet", "--out", tmp.path().to_str().unwrap()],
        &domain,
    );
    wait_for_live_run(&domain);
    let pid3 = pid_of(&domain, "agent", Some(3)).unwrap();
    signal(pid3, libc::SIGKILL);
    assert!(wait_until(Duration::from_secs(5), || pid_of(&domain, "agent", Some(3)).is_none()));
    // Robot 3 stands for 20 recorded ticks (a second), however slowly the machine runs them.
    wait_for_ticks(tmp.path(), recorded_ticks(tmp.path()) + 20);
    let started_ns = ipc::monotonic_ns();
    let agent = start_agent(3, &domain);
    let f = run.wait(WATCHDOG);
    ok(&f);
    let a = agent.wait(Duration::from_secs(10));
    assert!(a.status.success(), "the hand-started agent: {:?} {}", a.status, a.stderr);
    assert_domain_clean(&domain);

    let rec = recording(tmp.path());
    assert_every_tick_once(&rec);
    let ev = events(&rec);
    assert!(ev.iter().any(|(_, e)| matches!(e, Event::AgentExited { robot: 3, clean: false, .. })), "{ev:?}");
    assert!(!ev.iter().any(|(_, e)| matches!(e, Event::AgentRestarted { .. })), "{ev:?}");
    let s3 = sources(&rec, 3);
    let first_gap = s3.iter().position(|s| *s != CommandSource::Fresh).expect("a gap");
    assert_eq!(&s3[first_gap..first_gap + 2], &[CommandSource::Held, CommandSource::Held]);
    let back = first_gap + s3[first_gap..].iter().position(|s| *s == CommandSource::Fresh).expect("robot 3 back");
    assert!(s3[first_gap + 2..back].iter().all(|s| *s == CommandSource::Stopped));
    assert!(back - first_gap > 15, "stopped for about a second, got {} ticks", back - first_gap);
    // Rejoined soon after it was started: the first tick scheduled after the start is k_s. (A
    // quiet machine takes 2 ticks; the margin is 2 s, so that a loaded one cannot break it.)
    let k_s = rec.frames.iter().position(|f| f.timing.scheduled_ns >= started_ns).unwrap();
    assert!(back <= k_s + 40, "agent started before tick {k_s}, first command at tick {back}");
    // Driving again from then on (under load a command may come late; most ticks are fresh).
    let fresh = s3[back..].iter().filter(|s| **s == CommandSource::Fresh).count();
    assert!(2 * fresh > s3.len() - back, "{fresh} of {} ticks fresh after it rejoined", s3.len() - back);
    let s = summary(tmp.path());
    // The summary counts what the recording holds (a late command under load is held too).
    for (r, what, key) in
        [(3, CommandSource::Held, "held_ticks_per_robot"), (3, CommandSource::Stopped, "stopped_ticks_per_robot")]
    {
        let n = sources(&rec, r).iter().filter(|s| **s == what).count() as u64;
        assert_eq!(s[key][r - 1].as_u64().unwrap(), n, "{key}: {s}");
    }
    assert!(s["stopped_ticks_per_robot"][2].as_u64().unwrap() >= (back - first_gap - 2) as u64);
    assert_eq!(s["restarts"], serde_json::json!([0, 0, 0]));
    assert_eq!(s["settled"], true, "{s}");
    let poses = std::fs::read_to_string(tmp.path().join("poses.csv")).unwrap();
    assert!(
        poses.lines().any(|l| l.starts_with(&format!("{},", first_gap)) && l.contains(",3,") && l.contains(",held,"))
    );
    assert!(poses.lines().any(|l| l.contains(",stopped,")));
}

#[test]
fn a_killed_launcher_takes_its_children_along_and_the_domain_stays_usable() {
    let _cpu = shared_cpu();
    let domain = unique_domain("launchkill");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(&["--duration", "20", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
    wait_for_live_run(&domain);
    wait_for_ticks(tmp.path(), 5);
    signal(run.pid(), libc::SIGKILL);
    let f = run.wait(Duration::from_secs(10));
    assert!(f.status.code().is_none());
    let gone = wait_until(Duration::from_secs(2), || processes_of(&domain).is_empty());
    assert!(gone, "left running 2 s after the launcher died: {:?}", processes_of(&domain));
    // What was recorded up to then reads back.
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    assert!(summary(tmp.path())["ticks"].as_u64().unwrap() >= 5);
    // The next launch in the domain cleans up what the dead one left, and runs.
    let next = tempfile::tempdir().unwrap();
    let f = launch(
        &["--mode", "lockstep", "--duration", "2", "--quiet", "--out", next.path().to_str().unwrap()],
        &domain,
        WATCHDOG,
    );
    ok(&f);
    assert_domain_clean(&domain);
    assert_eq!(summary(next.path())["complete"], true);
}

#[test]
fn a_killed_plant_ends_the_run_with_an_error_and_a_readable_recording() {
    let _cpu = shared_cpu();
    let domain = unique_domain("plantkill");
    let tmp = tempfile::tempdir().unwrap();
    let run = start_launch(&["--duration", "20", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
    wait_for_live_run(&domain);
    wait_for_ticks(tmp.path(), 5);
    signal(pid_of(&domain, "plant", None).unwrap(), libc::SIGKILL);
    let killed = Instant::now();
    let f = run.wait(WATCHDOG);
    let took = killed.elapsed();
    // Bounded well inside the run's remaining 19 s, with room for a loaded machine (a quiet one
    // takes about 0.1 s).
    assert!(took < STOP_BOUND, "the launcher took {took:?} to end the run:\n{}", tail(&f.stderr, 20));
    assert_eq!(f.status.code(), Some(1));
    assert!(f.stderr.contains("the plant exited") && f.stderr.contains("SIGKILL"), "{}", f.stderr);
    assert_domain_clean(&domain);
    let rec = recording(tmp.path());
    assert!(rec.frames.len() >= 5, "{} frames", rec.frames.len());
    assert!(rec.frames.iter().enumerate().all(|(k, f)| f.tick == k as u64));
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    assert_eq!(summary(tmp.path())["ticks"], rec.frames.len() as u64);
}

#[test]
fn sigint_sigterm_and_sighup_stop_the_run_and_write_the_summary() {
    let _cpu = shared_cpu();
    // SIGHUP (the terminal closed) as SIGTERM: not the default action, which ends the launcher at
    // once (exit 129) and leaves its children's files and shared memory behind.
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        let domain = unique_domain("signal");
        let tmp = tempfile::tempdir().unwrap();
        let run = start_launch(&["--duration", "20", "--quiet", "--out", tmp.path().to_str().unwrap()], &domain);
        wait_for_live_run(&domain);
        // Acts on what the run recorded, not on how long it has had: five ticks in run.bin.
        wait_for_ticks(tmp.path(), 5);
        // The signal reaches the tick loop's thread, whose sleep it cuts short: every other
        // thread blocks it (one that took it would leave the loop sleeping on, the run going).
        let threads = thread_signal_masks(run.pid());
        let helpers: Vec<_> = threads.iter().filter(|t| t.0 != run.pid()).collect();
        assert!(!helpers.is_empty() && helpers.iter().all(|t| t.2), "signal {sig}: {threads:?}");
        assert!(threads.iter().any(|t| t.0 == run.pid() && !t.2), "signal {sig}: {threads:?}");
        signal(run.pid(), sig);
        let sent = Instant::now();
        let f = run.wait(WATCHDOG);
        let dir = tmp.path().display();
        let took = sent.elapsed();
        assert!(took < STOP_BOUND, "signal {sig}: took {took:?} ({dir}):\n{}", tail(&f.stderr, 20));
        assert_eq!(f.status.code(), Some(130), "signal {sig} ({dir}): {}", tail(&f.stderr, 20));
        assert!(f.stdout.contains("interrupted"), "{}", tail(&f.stdout, 20));
        assert_domain_clean(&domain);
        let s = summary(tmp.path());
        assert_eq!(s["complete"], false);
        assert_eq!(s["ticks"], recording(tmp.path()).frames.len() as u64, "{s}");
        assert!(s["ticks"].as_u64().unwrap() >= 5, "signal {sig} ({dir}): {s}");
    }
}

#[test]
fn kills_on_consecutive_ticks_each_hit_a_live_agent_and_the_summary_counts_what_run_bin_records() {
    let _cpu = shared_cpu();
    let domain = unique_domain("killrace");
    let tmp = tempfile::tempdir().unwrap();
    // Agent 2 killed at 20 consecutive ticks (each kill hits the agent restarted at the tick
    // before, which lockstep reaches within microseconds of the SIGKILL), agent 3 every other tick.
    let mut kills: Vec<String> = (100..120).map(|k| format!("2@{k}")).collect();
    kills.extend((300..310).step_by(2).map(|k| format!("3@{k}")));
    let mut args = vec!["--mode", "lockstep", "--duration", "40", "--restart-backoff", "0", "--max-restarts", "100"];
    args.extend(["--quiet", "--no-plots", "--no-mcap", "--out", tmp.path().to_str().unwrap()]);
    for k in &kills {
        args.extend(["--kill", k.as_str()]);
    }
    let f = launch(&args, &domain, WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    assert!(!f.stderr.contains("is not running"), "a kill missed its agent:\n{}", f.stderr);
    let rec = recording(tmp.path());
    assert_every_tick_once(&rec);
    let ev = events(&rec);
    let count = |robot: u32, what: fn(&Event) -> Option<u32>| ev.iter().filter(|(_, e)| what(e) == Some(robot)).count();
    let killed = |e: &Event| if let Event::AgentKilled { robot, .. } = e { Some(*robot) } else { None };
    let exited = |e: &Event| if let Event::AgentExited { robot, .. } = e { Some(*robot) } else { None };
    let restarted = |e: &Event| if let Event::AgentRestarted { robot, .. } = e { Some(*robot) } else { None };
    assert_eq!((count(2, killed), count(3, killed)), (20, 5), "{ev:?}");
    // Each kill hit another process, which exited once, with SIGKILL, in the frame of its kill.
    let mut pids: Vec<u32> = ev
        .iter()
        .filter_map(|(_, e)| match e {
            Event::AgentKilled { pid, .. } => Some(*pid),
            _ => None,
        })
        .collect();
    pids.sort();
    pids.dedup();
    assert_eq!(pids.len(), 25, "a process was killed twice: {ev:?}");
    for (k, e) in &ev {
        if let Event::AgentKilled { robot, .. } = e {
            let exit = ev.iter().filter(|(t, x)| t == k && exited(x) == Some(*robot)).count();
            assert_eq!(exit, 1, "tick {k}: agent {robot}'s exit: {ev:?}");
        }
    }
    assert!(ev.iter().all(|(_, e)| !matches!(e, Event::AgentExited { status, .. } if !status.contains("SIGKILL"))));
    // summary.json counts exactly what run.bin records.
    let s = summary(tmp.path());
    let per_robot =
        |what: fn(&Event) -> Option<u32>| -> serde_json::Value { (1..=3).map(|r| count(r, what) as u64).collect() };
    assert_eq!(s["agent_exits"], per_robot(exited));
    assert_eq!(s["restarts"], per_robot(restarted));
    assert_eq!(s["agent_exits"], serde_json::json!([0, 20, 5]));
    assert_eq!(s["restarts"], serde_json::json!([0, 20, 5]));
    assert_eq!(s["given_up"], serde_json::json!([0, 0, 0]));
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    assert_eq!(summary(tmp.path()), s, "the report counts the same");
}

#[test]
fn an_agent_given_up_after_max_restarts_ends_the_run_with_exit_1() {
    let _cpu = shared_cpu();
    let domain = unique_domain("givenup");
    let tmp = tempfile::tempdir().unwrap();
    let args = ["--mode", "lockstep", "--duration", "20", "--restart-backoff", "0", "--max-restarts", "1"];
    let mut args = args.to_vec();
    args.extend(["--kill", "2@100", "--kill", "2@200", "--quiet", "--no-plots", "--out", tmp.path().to_str().unwrap()]);
    let f = launch(&args, &domain, WATCHDOG);
    assert_eq!(f.status.code(), Some(1), "{}", f.stderr);
    assert!(f.stderr.contains("gave up agent 2 after max_restarts restarts"), "{}", f.stderr);
    assert_domain_clean(&domain);
    let rec = recording(tmp.path());
    assert_every_tick_once(&rec);
    assert!(
        events(&rec).iter().any(|(k, e)| *k == 200 && matches!(e, Event::RestartsExhausted { robot: 2, restarts: 1 }))
    );
    let s = summary(tmp.path());
    assert_eq!(s["given_up"], serde_json::json!([0, 1, 0]));
    assert_eq!(s["restarts"], serde_json::json!([0, 1, 0]));
    assert_eq!(s["complete"], true, "the run folder is complete");
    // Robot 2 stands still from then on.
    assert!(sources(&rec, 2)[203..].iter().all(|c| *c == CommandSource::Stopped));
}

/// Waits until `pid` runs with its iceoryx2 node in `domain`.
pub(crate) fn wait_for_node(domain: &str, pid: u32) {
    let d = ipc::Domain::new(domain).unwrap();
    let up = wait_until(Duration::from_secs(20), || {
        ipc::list_nodes(&d).unwrap_or_default().iter().any(|n| n.alive && n.pid == pid)
    });
    assert!(up, "{pid} never showed up in {domain}");
}

#[test]
fn a_second_plant_is_refused_at_once_naming_the_first_and_the_run_is_untouched() {
    let _cpu = shared_cpu();
    let domain = unique_domain("plant2");
    let (clean, tmp) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    // 10,001 lockstep ticks: long enough to be caught live.
    let args = |out: &Path| {
        ["--mode", "lockstep", "--duration", "500", "--quiet", "--no-plots", "--no-mcap", "--out"]
            .iter()
            .map(|s| s.to_string())
            .chain([out.display().to_string()])
            .collect::<Vec<_>>()
    };
    let clean_args = args(clean.path());
    ok(&launch(&clean_args.iter().map(String::as_str).collect::<Vec<_>>(), &domain, WATCHDOG));
    assert_domain_clean(&domain);

    let run_args = args(tmp.path());
    let run = start_launch(&run_args.iter().map(String::as_str).collect::<Vec<_>>(), &domain);
    assert!(wait_until(Duration::from_secs(20), || pid_of(&domain, "plant", None).is_some()));
    let plant = pid_of(&domain, "plant", None).unwrap();
    // Its node exists once it holds the plant's lock: a second plant started before that would
    // take the lock itself (and the first be refused), which a slow start under load allowed.
    wait_for_node(&domain, plant);
    // The run holds still meanwhile, so that it is surely live when the second plant comes.
    signal(run.pid(), libc::SIGSTOP);
    let started = Instant::now();
    let mut cmd = std::process::Command::new(bin("plant"));
    cmd.arg("--domain").arg(&domain);
    let second = Watched::spawn(cmd, "a second plant").wait(Duration::from_secs(30));
    let took = started.elapsed();
    signal(run.pid(), libc::SIGCONT);
    assert_eq!(second.status.code(), Some(1), "{}", second.stderr);
    let said = format!("a plant is already running in domain `{domain}` (pid {plant} on host ");
    assert!(second.stderr.contains(&said), "{}", second.stderr);
    assert!(took < Duration::from_secs(5), "refused after {took:?}, not at once");
    let f = run.wait(WATCHDOG);
    ok(&f);
    assert_domain_clean(&domain);
    // Exactly the clean run's trajectory: no frame of the second plant in it.
    assert_every_tick_once(&recording(tmp.path()));
    let poses = |d: &Path| std::fs::read(d.join("poses.csv")).unwrap();
    assert!(poses(tmp.path()) == poses(clean.path()), "poses.csv differs from the clean run's");
    assert_eq!(summary(tmp.path())["late_commands"], 0);
}

#[test]
fn a_lone_agent_or_plant_in_a_domain_without_a_run_leaves_nothing_behind() {
    let _cpu = shared_cpu();
    for (binary, sig) in [("agent", libc::SIGTERM), ("plant", libc::SIGHUP)] {
        let domain = unique_domain(&format!("lone{binary}"));
        let mut cmd = std::process::Command::new(bin(binary));
        if binary == "agent" {
            cmd.args(["--id", "1"]);
        }
        cmd.arg("--domain").arg(&domain);
        let lone = Watched::spawn(cmd, binary);
        wait_for_node(&domain, lone.pid());
        assert!(!files_of(&domain).is_empty(), "{binary}: its node has files");
        signal(lone.pid(), sig);
        let f = lone.wait(Duration::from_secs(30));
        // Told to stop while it waited for a run: it leaves quietly (no "no run is live" line,
        // which a launcher that gave up at the start would make its children print).
        assert_eq!(f.status.code(), Some(0), "{binary}: {}", f.stderr);
        assert!(!f.stderr.contains("no run is live"), "{binary}: {}", f.stderr);
        // Not even iceoryx2's `…global_mgmt`, nor the lock file.
        assert_domain_clean(&domain);
    }
}
