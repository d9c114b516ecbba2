//! Placement across real processes: `--cpus` puts the launcher and every child where it says and
//! the run folder says where each ran; a CPU the machine does not have is refused before anything
//! starts; a pause (SIGSTOP, then SIGCONT, which cuts the processes' waits short) is survived.
//! `--rt-priority` is taken where SCHED_FIFO is permitted and refused once, naming the limit, where not.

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

/// Whether this process may take SCHED_FIFO (root, CAP_SYS_NICE or an RLIMIT_RTPRIO): tried on a
/// thread that ends at once.
fn fifo_permitted() -> bool {
    std::thread::spawn(|| {
        let param = libc::sched_param { sched_priority: 10 };
        // SAFETY: a valid sched_param; the policy of this short-lived thread only.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 }
    })
    .join()
    .unwrap()
}

/// `CAP_SYS_NICE` of linux/capability.h (not in the libc crate).
const CAP_SYS_NICE: libc::c_ulong = 23;

/// A lockstep run with `--rt-priority 10`; `refuse` takes CAP_SYS_NICE from its bounding set and
/// sets RLIMIT_RTPRIO to 0 first, so that SCHED_FIFO is not permitted even to root.
fn rt_run(refuse: bool, domain: &str, out: &std::path::Path) -> Finished {
    let args = ["--mode", "lockstep", "--duration", "1", "--quiet", "--no-plots", "--no-mcap", "--rt-priority", "10"];
    let mut cmd = launch_command(&args, domain);
    cmd.arg("--out").arg(out);
    if refuse {
        use std::os::unix::process::CommandExt;
        // SAFETY: only system calls between fork and exec.
        unsafe {
            cmd.pre_exec(|| {
                // Without CAP_SETPCAP (not root) the drop fails, and the limit alone refuses FIFO.
                libc::prctl(libc::PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0);
                let none = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
                if libc::setrlimit(libc::RLIMIT_RTPRIO, &none) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            })
        };
    }
    Watched::spawn(cmd, "launch --rt-priority 10").wait(WATCHDOG)
}

#[test]
fn rt_priority_is_taken_where_permitted_and_refused_once_with_the_limit_to_raise() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    // Refused: the run goes on with the normal scheduler, and the launcher says so once.
    let domain = unique_domain("rtno");
    let out = tmp.path().join("refused");
    let f = rt_run(true, &domain, &out);
    assert!(f.status.success(), "{}\n{}", f.stdout, f.stderr);
    assert_eq!(f.stderr.matches("SCHED_FIFO is not permitted").count(), 1, "{}", f.stderr);
    assert!(f.stderr.contains("CAP_SYS_NICE") && f.stderr.contains("ulimit -r"), "{}", f.stderr);
    assert!(!f.stderr.contains("without locked memory"), "not realtime, nothing to lock: {}", f.stderr);
    let res = json(&out.join("resources.json"));
    assert_eq!(res["placement"]["rt_priority"], serde_json::Value::Null, "{res}");
    assert_eq!(summary(&out)["ticks"], 21, "the whole run");
    assert_domain_clean(&domain);
    // Permitted (as root, or with CAP_SYS_NICE): SCHED_FIFO in force, memory locked, silently.
    if !fifo_permitted() {
        eprintln!("placement: SCHED_FIFO is not permitted to the tests here; the permitted path is not run");
        return;
    }
    let domain = unique_domain("rtyes");
    let out = tmp.path().join("taken");
    let f = rt_run(false, &domain, &out);
    assert!(f.status.success(), "{}\n{}", f.stdout, f.stderr);
    assert!(!f.stderr.contains("not permitted") && !f.stderr.contains("without locked memory"), "{}", f.stderr);
    let res = json(&out.join("resources.json"));
    assert_eq!(res["placement"]["rt_priority"], 10, "{res}");
    assert_eq!(res["processes"].as_array().unwrap().len(), 5, "{res}");
    for p in res["processes"].as_array().unwrap() {
        assert!(p["minor_faults"].as_u64().is_some() && p["major_faults"].as_u64().is_some(), "{p}");
    }
    assert_eq!(summary(&out)["ticks"], 21, "the whole run");
    assert_domain_clean(&domain);
}
