//! What the processes write, across real processes: a Python controller's lines reach the
//! launcher's terminal with `agent 2: ` in front, the run folder's `logs/agent-2.log`, `run.bin`
//! and `run.mcap`'s `/log` with their level; a controller that writes megabytes is cut at the cap
//! and said once. Lockstep.

use foxglove::Decode;
use std::path::Path;
use std::time::Duration;
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

fn python_agent(dir: &Path, body: &str) -> String {
    let path = dir.join("talk.py");
    let code = format!(
        "import sys\nimport formation\nfrom formation import log\n\ndef control(s):\n{body}\n    return (0.1, 0.1)\n\nformation.run_agent(control)\n"
    );
    std::fs::write(&path, code).unwrap();
    format!("2={} {}", venv_python().display(), path.display())
}

/// `/log` of run.mcap: (name, level, message).
fn mcap_log(path: &Path) -> Vec<(String, i32, String)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/log")
        .map(|m| {
            let l = foxglove::messages::Log::decode(&m.data[..]).unwrap();
            (l.name, l.level, l.message)
        })
        .collect()
}

#[test]
fn a_controllers_lines_are_prefixed_kept_recorded_and_in_the_log_topic_with_their_level() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("logs");
    // print() without flush: the package makes the pipe line-buffered.
    let agent = python_agent(
        tmp.path(),
        "    import time\n    time.sleep(0.005)\n    if s.tick % 10 == 0:\n        print(f'tick {s.tick}: plain')\n        log.warning(f'tick {s.tick}: careful')",
    );
    let out = tmp.path().join("run");
    let args = [
        "--mode",
        "lockstep",
        "--duration",
        "2",
        "--quiet",
        "--no-plots",
        "--agent",
        &agent,
        "--out",
        out.to_str().unwrap(),
    ];
    let f = launch(&args, &domain, WATCHDOG);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    assert!(f.stdout.contains("agent 2: tick 10: plain"), "{}", f.stdout);
    assert!(f.stderr.contains("agent 2: warning: tick 10: careful"), "{}", f.stderr);
    let kept = std::fs::read_to_string(out.join("logs/agent-2.log")).unwrap();
    for k in [0, 10, 20, 30, 40] {
        assert!(
            kept.contains(&format!("tick {k}: plain\n")) && kept.contains(&format!("warning: tick {k}: careful\n")),
            "{kept}"
        );
    }
    // In run.bin, each line in a frame no earlier than the tick it was written at, with its level.
    // (A line its reader thread takes in after the last frame is in the log file and on the
    // terminal only: the controller sleeps 5 ms a tick so that the run outlasts such a lag.)
    let rec = launch::run_folder::recording::read_recording(&out.join("run.bin")).unwrap();
    let recorded: Vec<(u64, &launch::run_folder::recording::LogRecord)> =
        rec.frames.iter().flat_map(|fr| fr.logs.iter().map(move |l| (fr.tick, l))).collect();
    let of = |text: &str| recorded.iter().find(|(_, l)| l.text == text).copied();
    let (k, plain) = of("tick 0: plain").expect("tick 0's print recorded");
    assert_eq!((plain.process.as_str(), plain.level), ("agent 2", launch::run_folder::recording::LogLevel::Info));
    let (j, warn) = of("warning: tick 0: careful").expect("tick 0's warning recorded");
    assert_eq!((warn.process.as_str(), warn.level), ("agent 2", launch::run_folder::recording::LogLevel::Warning));
    assert!(k <= 40 && j <= 40, "{k} {j}");
    for (tick, l) in &recorded {
        let written: u64 = l.text.trim_start_matches("warning: ").trim_start_matches("tick ").split(':').next().unwrap().parse().unwrap();
        assert!(*tick >= written, "{:?} recorded at tick {tick}", l.text);
    }
    // /log: the agent's lines with their levels (foxglove Log levels: 2 info, 3 warning).
    let log = mcap_log(&out.join("run.mcap"));
    assert!(log.contains(&("agent 2".into(), 2, "tick 0: plain".into())), "{log:?}");
    assert!(log.contains(&("agent 2".into(), 3, "warning: tick 0: careful".into())), "{log:?}");
    // launch report makes the same run.mcap from run.bin alone.
    let before = std::fs::read(out.join("run.mcap")).unwrap();
    let r = report(&out);
    assert!(r.status.success(), "{}", r.stderr);
    assert!(std::fs::read(out.join("run.mcap")).unwrap() == before, "report wrote another run.mcap");
    assert_domain_clean(&domain);
}

#[test]
fn a_controller_that_writes_megabytes_is_cut_at_the_cap_and_says_so_once() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let domain = unique_domain("logcap");
    // 100 lines of 1 kB per tick over 41 ticks: 4 MB.
    let agent = python_agent(tmp.path(), "    for i in range(100):\n        print('x' * 1000)");
    let out = tmp.path().join("run");
    let args = [
        "--mode",
        "lockstep",
        "--duration",
        "2",
        "--quiet",
        "--no-plots",
        "--no-mcap",
        "--agent",
        &agent,
        "--out",
        out.to_str().unwrap(),
    ];
    let f = launch(&args, &domain, WATCHDOG);
    assert!(f.status.success(), "{}", tail(&f.stderr, 20));
    assert_eq!(f.stderr.matches("agent 2: (its output beyond 1 MiB is not kept").count(), 1, "{}", tail(&f.stderr, 5));
    let kept = std::fs::metadata(out.join("logs/agent-2.log")).unwrap().len();
    assert!((1_000_000..=(1 << 20) + 200).contains(&kept), "logs/agent-2.log is {kept} bytes");
    let text = std::fs::read_to_string(out.join("logs/agent-2.log")).unwrap();
    assert!(text.trim_end().ends_with("bytes per process]"), "{}", &text[text.len() - 200..]);
    // The recording holds at most the cap of lines too.
    let bin = std::fs::metadata(out.join("run.bin")).unwrap().len();
    assert!(bin < (1 << 20) + 200_000, "run.bin is {bin} bytes");
    assert!(f.stdout.len() < (1 << 20) + 100_000, "the terminal got {} bytes", f.stdout.len());
    assert_domain_clean(&domain);
}
