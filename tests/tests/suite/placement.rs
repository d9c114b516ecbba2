//! Placement across real processes: `--cpus` puts the launcher and every child where it says and
//! the run folder says where each ran; a CPU the machine does not have is refused before anything
//! starts; a pause (SIGSTOP, then SIGCONT, which cuts the processes' waits short) is survived.

use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn cpus_auto_places_every_process_on_one_cpu_and_says_so() {
    let _cpu = shared_cpu();
    let domain = unique_domain("cpusauto");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let f = launch(&["--mode", "lockstep", "--quiet", "--no-plots", "--cpus", "auto", "--out", out], &domain, WATCHDOG);
    assert!(f.status.success(), "{}\n{}", f.stdout, f.stderr);
    let allowed = launch::supervision::cpu_placement::allowed_cpus();
    let auto = scenario::cpus::format_list(&launch::supervision::cpu_placement::auto_cpus(&allowed));
    let res = json(&tmp.path().join("resources.json"));
    assert_eq!(res["placement"]["cpus"], auto.as_str());
    let procs = res["processes"].as_array().unwrap();
    assert_eq!(procs.len(), 5, "launch, plant, 3 agents");
    for p in procs {
        assert_eq!(p["cpus"], auto.as_str(), "{p}");
    }
    let s = summary(tmp.path());
    assert_eq!(s["placement"]["cpus"], auto.as_str());
    assert_eq!(s["placement"]["processes"].as_array().unwrap().len(), 5);
    assert_domain_clean(&domain);
}

#[test]
fn cpus_the_machine_lacks_are_refused_naming_the_value() {
    let domain = unique_domain("cpusbad");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let f = launch(&["--mode", "lockstep", "--cpus", "0,1023", "--out", out.to_str().unwrap()], &domain, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("`--cpus 0,1023`") && f.stderr.contains("CPU 1023"), "{}", f.stderr);
    let f = launch(&["--mode", "lockstep", "--cpus", "one", "--out", out.to_str().unwrap()], &domain, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("`one`"), "{}", f.stderr);
    assert!(!out.exists(), "nothing written");
    assert_domain_clean(&domain);
}

#[test]
fn a_paused_and_resumed_system_carries_on() {
    let _cpu = shared_cpu();
    let domain = unique_domain("pause");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let run = start_launch(&["--mode", "realtime", "--duration", "3", "--quiet", "--no-plots", "--out", out], &domain);
    wait_for_live_run(&domain);
    std::thread::sleep(Duration::from_millis(500));
    let pids: Vec<u32> =
        [pid_of(&domain, "plant", None), pid_of(&domain, "agent", Some(1)), pid_of(&domain, "agent", Some(2))]
            .into_iter()
            .flatten()
            .collect();
    assert_eq!(pids.len(), 3, "plant and agents 1, 2 found");
    for &p in &pids {
        signal(p, libc::SIGSTOP);
    }
    std::thread::sleep(Duration::from_millis(200));
    for &p in &pids {
        signal(p, libc::SIGCONT);
    }
    let f = run.wait(WATCHDOG);
    assert!(f.status.success(), "{}\n{}", f.stdout, f.stderr);
    let s = summary(tmp.path());
    assert_eq!(s["complete"], true, "{s}");
    assert_eq!(s["ticks"], 61);
    let exits: u64 = s["agent_exits"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum();
    assert_eq!(exits, 0, "no agent left on SIGCONT: {s}");
    assert_domain_clean(&domain);
}
