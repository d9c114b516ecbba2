//! `launch bench --quick`: the output is complete and consistent (keys present, p50 ≤ p99 ≤ max,
//! counts right). Never a timing threshold: the figures themselves are for BENCHMARKS.md.

use std::time::Duration;
use tests::*;

const TRANSPORTS: [&str; 5] = ["iceoryx2", "iceoryx2_futex", "baseline", "floor", "futex_floor"];

fn ordered(v: &serde_json::Value, what: &str) {
    let keys = ["p50_us", "p90_us", "p99_us", "p999_us", "max_us"];
    let vals: Vec<f64> =
        keys.iter().map(|k| v[*k].as_f64().unwrap_or_else(|| panic!("{what}: no {k} in {v}"))).collect();
    assert!(vals[0] > 0.0, "{what}: p50 {}", vals[0]);
    assert!(vals.windows(2).all(|w| w[0] <= w[1]), "{what}: percentiles out of order {vals:?}");
}

#[test]
fn quick_bench_writes_complete_consistent_figures() {
    // A benchmark: its loaded rows keep a busy loop on every CPU for seconds, its `--rt-priority`
    // rows run under SCHED_FIFO, and its payload peer is pinned to CPU 1. Beside the realtime
    // tests' SCHED_FIFO processes (which a normal-priority peer cannot preempt) its peer once went
    // 10 s without an acknowledgement, beside four busy loops: it runs alone.
    let _cpu = exclusive();
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = std::process::Command::new(bin("launch"));
    let python =
        format!("2={} {}", venv_python().display(), repo_root().join("examples/python/paper_agent.py").display());
    cmd.arg("bench").arg("--quick").arg("--robots").arg("3,6").arg("--out").arg(tmp.path());
    cmd.arg("--other-agent").arg(&python);
    let run = Watched::spawn(cmd, "launch bench --quick");
    let pid = run.pid();
    let f = run.wait(Duration::from_secs(300));
    assert!(f.status.success(), "{}\n{}", f.stdout, f.stderr);
    let mut domains = vec!["payload".to_string(), "rt".into(), "rt-short".into(), "rtfx".into(), "rtfx-short".into()];
    domains.extend(["x-rt".to_string(), "x-rt-short".into()]);
    domains.extend(["ldcpu".to_string(), "ldcpu-short".into(), "ldcpu-rt".into(), "ldcpu-rt-short".into()]);
    for p in ["1c-", "sp-", "n6-"] {
        domains.extend(TRANSPORTS.iter().map(|t| format!("{p}{t}")));
    }
    for d in domains {
        assert_domain_clean(&format!("bench{pid}-{d}"));
        let domain = ipc::Domain::new(&format!("bench{pid}-{d}")).unwrap();
        assert!(!bench::sockets::socket_dir(&domain).exists(), "socket folder of {d} left");
        assert!(!bench::futex::board_path(&domain).exists(), "futex board of {d} left");
    }
    for line in [
        "cycle: lockstep",
        "iceoryx2 / floor",
        "iceoryx2 futex events / futex floor",
        "payload, one hop",
        "realtime 20 Hz, socket events",
        "realtime 20 Hz, futex events",
        "realtime 20 Hz, socket events, under cpu load, 3 s",
        "realtime 20 Hz, socket events, under cpu load, --rt-priority 10",
        "page faults per tick",
    ] {
        assert!(f.stdout.contains(line), "table lacks `{line}`:\n{}", f.stdout);
    }

    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tmp.path().join("bench.json")).unwrap()).unwrap();
    assert_eq!(j["robots"], 3);
    // The Python agent's row: its CPU per tick and hops beside our agents' of the same run.
    let o = &j["realtime_other_agent"];
    assert!(o["agents"][1].as_str().unwrap().ends_with("paper_agent.py"), "{}", o["agents"]);
    assert_eq!(o["agents"][0], "agent");
    // A figure per process (long run minus short run: with --quick's 3 s a Python agent's start-up
    // varies more than its ticks cost, so only its presence is checked, never its size).
    for name in ["agent 1", "agent 2", "agent 3"] {
        assert!(o["cpu_us_per_tick"][name].as_f64().is_some_and(f64::is_finite), "{name}: {}", o["cpu_us_per_tick"]);
    }
    for robot in ["robot 1", "robot 2"] {
        ordered(&o["hops_per_robot"][robot]["plant_to_agent"], &format!("python row {robot}"));
    }
    assert!(f.stdout.contains("with another agent"), "{}", f.stdout);
    for t in TRANSPORTS {
        let c = &j["cycle"][t];
        ordered(c, &format!("cycle {t}"));
        assert_eq!(c["cycles"], 3000, "{t}: 2 rounds of 1500 cycles");
        assert_eq!(c["samples"], 3000);
        assert!(c["cycles_per_s"].as_f64().unwrap() > 0.0);
        // Every process sleeps in a lockstep cycle, most of them once per cycle; how often depends
        // on the scheduler (a plant that yields finds the commands in and the next tick too, on
        // a loaded machine more so), so the counts are only checked to be there and to add up.
        let w = &c["switches_per_cycle"];
        for k in ["launch", "plant", "agents", "total"] {
            assert!(w[k].as_f64().unwrap() > 0.0, "{t}: {k} wake-ups per cycle {w}");
        }
        let sum = w["launch"].as_f64().unwrap() + w["plant"].as_f64().unwrap() + w["agents"].as_f64().unwrap();
        assert!((w["total"].as_f64().unwrap() - sum).abs() < 1e-9, "{t}: total is the sum {w}");
        assert!(w["involuntary_total"].as_f64().is_some());
        for hop in ["plant_to_agent", "agent_to_plant"] {
            let h = &j["hops"][t][hop];
            ordered(h, &format!("{t} {hop}"));
            assert_eq!(h["samples"], 9000, "{t} {hop}: one per robot per cycle");
        }
    }
    let ratios = [
        "p50_vs_floor",
        "p99_vs_floor",
        "p50_vs_baseline",
        "p99_vs_baseline",
        "p50_vs_futex_floor",
        "futex_events_p50_vs_futex_floor",
        "futex_events_p99_vs_futex_floor",
        "futex_events_p50_vs_floor",
        "futex_events_cycles_per_s_vs_futex_floor",
        "futex_events_p50_vs_socket_events",
    ];
    for r in ratios {
        assert!(j["ratios"][r].as_f64().unwrap() > 0.0, "{r}");
    }
    // Both placements, every transport, the same keys as `cycle`; the default is the spread one.
    for p in ["one_core", "spread"] {
        let pl = &j["placements"][p];
        assert!(pl["cpus"].as_str().is_some_and(|c| !c.is_empty()), "{p}: cpus");
        for t in TRANSPORTS {
            let c = &pl["cycle"][t];
            ordered(c, &format!("{p} {t}"));
            assert_eq!(c["cycles"], 3000, "{p} {t}");
            let keys = |v: &serde_json::Value| v.as_object().unwrap().keys().cloned().collect::<Vec<_>>();
            assert_eq!(keys(c), keys(&j["cycle"][t]), "{p} {t}: the keys of `cycle`");
        }
        for r in ratios {
            assert!(pl["ratios"][r].as_f64().unwrap() > 0.0, "{p} {r}");
        }
    }
    assert_eq!(j["placements"]["spread"]["cycle"], j["cycle"], "`cycle` is the spread placement's");
    assert_eq!(j["placements"]["one_core"]["cpus"].as_str().unwrap().split(',').count(), 1);
    let scaling = j["scaling"].as_array().unwrap();
    assert_eq!(scaling.len(), 1, "--robots 3,6: the 3 is the main section");
    assert_eq!(scaling[0]["robots"], 6);
    for t in TRANSPORTS {
        ordered(&scaling[0]["cycle"][t], &format!("6 robots {t}"));
        assert_eq!(scaling[0]["cycle"][t]["cycles"], 500);
    }
    let payload = j["payload"].as_array().unwrap();
    let sizes: Vec<u64> = payload.iter().map(|p| p["bytes"].as_u64().unwrap()).collect();
    assert_eq!(sizes, vec![64, 4096, 65536, 1 << 20, 4 << 20]);
    for p in payload {
        for t in ["iceoryx2", "baseline"] {
            ordered(&p[t], &format!("payload {} {t}", p["bytes"]));
            let expected = if p["bytes"].as_u64().unwrap() >= 1 << 20 { 50 } else { 200 };
            assert_eq!(p[t]["samples"], expected);
        }
    }
    realtime(&j["realtime"], "socket");
    realtime(&j["realtime_futex"], "futex");
    // Under a busy loop per CPU, with the normal scheduler and with --rt-priority 10 (in force
    // where SCHED_FIFO is permitted, as root in CI; the run goes on without it elsewhere).
    let loaded = j["realtime_loaded"].as_array().unwrap();
    assert_eq!(loaded.len(), 2, "--quick: cpu load, both schedulers");
    for (rt, asked) in loaded.iter().zip([serde_json::Value::Null, 10.into()]) {
        realtime(rt, "socket");
        assert_eq!(rt["load"], "cpu");
        assert_eq!(rt["rt_priority_asked"], asked);
        assert!(rt["late_commands"].as_u64().is_some(), "{rt}");
        for key in ["minor_faults_per_tick", "major_faults_per_tick"] {
            assert!(rt[key]["total"].as_f64().is_some_and(f64::is_finite), "{key}: {rt}");
        }
    }
    assert_eq!(loaded[0]["rt_priority"], serde_json::Value::Null);
    assert!(loaded[1]["rt_priority"] == 10 || loaded[1]["rt_priority"].is_null(), "{}", loaded[1]);
    // The cycle paced at 20 Hz: every system's processes spent CPU and woke each tick, and the
    // totals add up; the idle wake-up was measured.
    let paced = &j["paced"];
    assert_eq!(paced["ticks"], 20);
    for t in ["iceoryx2", "iceoryx2_futex", "futex_floor"] {
        let p = &paced["systems"][t];
        let f = |k: &str| p[k].as_f64().unwrap_or_else(|| panic!("paced {t} {k}: {p}"));
        assert!(f("launch_us") > 0.0 && f("plant_us") > 0.0 && f("agents_us") > 0.0, "paced {t}: {p}");
        let sum = f("launch_us") + f("plant_us") + f("agents_us");
        assert!((f("cpu_us_per_tick") - sum).abs() < 1e-6 * sum.max(1.0), "paced {t}: {p}");
        // At least the three agents wake each tick.
        assert!(f("wakeups_per_tick") >= 3.0, "paced {t}: {p}");
    }
    assert!(paced["idle_wakeup_us"].as_f64().unwrap() > 0.0, "{paced}");

    let svg = std::fs::read_to_string(tmp.path().join("bench.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("bench.svg is well-formed");
    let texts: Vec<&str> = doc.descendants().filter_map(|n| n.text()).collect();
    for t in TRANSPORTS {
        assert!(texts.iter().any(|x| x.contains(t)), "bench.svg has no series {t}");
    }
}

/// One realtime section of a quick bench: 3 s at 20 Hz with `events`.
fn realtime(rt: &serde_json::Value, events: &str) {
    assert_eq!(rt["events"], events);
    assert_eq!(rt["rate_hz"], 20.0);
    assert_eq!(rt["ticks"], 61, "3 s at 20 Hz: ticks 0..=60");
    let (p50, p99, max) = (
        rt["jitter_p50_us"].as_f64().unwrap(),
        rt["jitter_p99_us"].as_f64().unwrap(),
        rt["jitter_max_us"].as_f64().unwrap(),
    );
    assert!(p50 <= p99 && p99 <= max, "jitter {p50} {p99} {max}");
    assert!(rt["deadline_misses"].as_u64().is_some());
    assert!(rt["cpu_percent"].as_f64().unwrap() > 0.0 && rt["peak_rss_kib"].as_u64().unwrap() > 0);
    let names: Vec<&str> = rt["processes"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    for n in ["launch", "plant", "agent 1", "agent 2", "agent 3"] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
        assert!(rt["cpu_us_per_tick"][n].as_f64().is_some_and(f64::is_finite), "cpu_us_per_tick lacks {n}");
        assert!(rt["switches_per_tick"][n].as_f64().is_some_and(f64::is_finite), "switches_per_tick lacks {n}");
    }
    for p in rt["processes"].as_array().unwrap() {
        assert!(p["cpus"].as_str().is_some_and(|c| c != "?"), "{p}: where it ran");
    }
    let total = rt["cpu_us_per_tick"]["total"].as_f64().unwrap();
    let sum: f64 = names.iter().map(|n| rt["cpu_us_per_tick"][*n].as_f64().unwrap()).sum();
    assert!((total - sum).abs() < 1e-6 * sum.abs().max(1.0), "total {total} is the sum {sum}");
    assert!(rt["short_run_ticks"].as_u64().unwrap() < 61);
    for hop in ["plant_to_agent", "agent_to_plant"] {
        ordered(&rt["hops"][hop], &format!("realtime {hop}"));
        assert!(rt["hops"][hop]["samples"].as_u64().unwrap() <= 3 * 61);
    }
}
