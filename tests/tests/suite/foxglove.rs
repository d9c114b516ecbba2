//! Foxglove across real processes: `run.mcap` read back with the `mcap` crate and checked against
//! `poses.csv` and `errors.csv` to the last bit (and written again by `launch report`), its `/log`
//! entries and `--log-time wall`, `--no-mcap`, WebSocket clients on `--live` (one receiving `/tf`,
//! one offering only `foxglove.websocket.v1`, ones that never read, the last tick in ten runs),
//! and `--live` on a busy address.

use crate::live_support::*;
use foxglove::Decode;
use foxglove::messages::FrameTransforms;
use launch::viz::encode::{ErrorsMsg, WheelsMsg, log_time_ns, yaw_quaternion};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

/// The messages of run.mcap by topic (log time, bytes), and its metadata by name.
struct Mcap {
    topics: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    encodings: BTreeMap<String, String>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
}

fn read_mcap(path: &Path) -> Mcap {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut topics: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut encodings = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        encodings.insert(m.channel.topic.clone(), m.channel.message_encoding.clone());
        topics.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.data.into_owned()));
    }
    let summary = mcap::Summary::read(&bytes).unwrap().expect("run.mcap has a summary");
    let metadata = summary
        .metadata_indexes
        .iter()
        .map(|i| {
            let m = mcap::read::metadata(&bytes, i).unwrap();
            (m.name, m.metadata)
        })
        .collect();
    Mcap { topics, encodings, metadata }
}

fn csv_rows(path: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().skip(1).map(|l| l.split(',').map(str::to_string).collect()).collect()
}

fn f(s: &str) -> f64 {
    s.parse().unwrap_or_else(|e| panic!("`{s}`: {e}"))
}

/// Every check of run.mcap against the run folder's CSVs, summary and recording.
pub(crate) fn check_mcap_against_csvs(dir: &Path) {
    let rec = launch::run_folder::recording::read_recording(&dir.join("run.bin")).unwrap();
    let m = read_mcap(&dir.join("run.mcap"));
    let n = rec.frames.len();
    let rate = rec.header.scenario.rate_hz;
    for topic in ["/tf", "/formation", "/errors", "/wheels"] {
        let msgs = &m.topics[topic];
        assert_eq!(msgs.len(), n, "{topic}: one message per tick");
        for (k, (t, _)) in msgs.iter().enumerate() {
            assert_eq!(*t, log_time_ns(k as u64, rate), "{topic}: log time of tick {k}");
            assert_eq!(*t, (k as u64) * (1e9 / rate) as u64, "{topic}: k·dt of tick {k}");
        }
    }
    assert_eq!(m.encodings["/tf"], "protobuf");
    assert_eq!(m.encodings["/errors"], "json");

    let poses = csv_rows(&dir.join("poses.csv"));
    let robots = rec.header.scenario.robots.len();
    assert_eq!(poses.len(), n * robots);
    for (k, ((_, tf), (_, wheels))) in m.topics["/tf"].iter().zip(&m.topics["/wheels"]).enumerate() {
        let tf = FrameTransforms::decode(tf.as_slice()).unwrap();
        let w: WheelsMsg = serde_json::from_slice(wheels).unwrap();
        assert_eq!((tf.transforms.len(), w.tick), (robots, k as u64));
        for (i, t) in tf.transforms.iter().enumerate() {
            let row = &poses[k * robots + i];
            assert_eq!((row[0].as_str(), row[2].as_str()), (k.to_string().as_str(), (i + 1).to_string().as_str()));
            assert_eq!((t.parent_frame_id.as_str(), t.child_frame_id.clone()), ("world", format!("robot_{}", i + 1)));
            let tr = t.translation.unwrap();
            assert_eq!(
                [tr.x.to_bits(), tr.y.to_bits(), tr.z.to_bits()],
                [f(&row[3]).to_bits(), f(&row[4]).to_bits(), 0]
            );
            assert_eq!(t.rotation, Some(yaw_quaternion(f(&row[5]))), "tick {k} robot {}", i + 1);
            assert_eq!(w.left_mps[i].to_bits(), f(&row[6]).to_bits());
            assert_eq!(w.right_mps[i].to_bits(), f(&row[7]).to_bits());
            assert_eq!(w.command[i], row[8]);
        }
    }
    let errors = csv_rows(&dir.join("errors.csv"));
    let edges = csv_rows(&dir.join("edges.csv"));
    for (k, (_, e)) in m.topics["/errors"].iter().enumerate() {
        let e: ErrorsMsg = serde_json::from_slice(e).unwrap();
        assert_eq!((e.tick, e.errors_m.len()), (k as u64, edges.len()));
        for (j, edge) in edges.iter().enumerate() {
            let row = &errors[k * edges.len() + j];
            // One naming, i < j: errors.csv, edges.csv (same place) and /errors alike.
            assert_eq!(e.edges[j], format!("{}-{}", row[2], row[3]));
            assert_eq!([&row[2], &row[3]], [&edge[0], &edge[1]], "edge {j}");
            assert!(f(&row[2]) < f(&row[3]), "edge {j}: {}-{}", row[2], row[3]);
            assert_eq!(e.distances_m[j].to_bits(), f(&row[4]).to_bits());
            assert_eq!(e.errors_m[j].to_bits(), f(&row[5]).to_bits(), "tick {k} edge {}", e.edges[j]);
        }
    }
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert_eq!(m.metadata["summary"]["json"], summary);
    let scenario: scenario::Scenario = toml::from_str(&m.metadata["scenario"]["toml"]).unwrap();
    assert_eq!(scenario, rec.header.scenario);
}

#[test]
fn run_mcap_matches_the_csvs_to_the_last_bit_and_report_writes_it_again() {
    let _cpu = shared_cpu();
    let domain = unique_domain("mcap");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let args = ["--mode", "lockstep", "--duration", "8", "--kill", "2@60", "--quiet", "--no-plots", "--out", out];
    let fin = launch(&args, &domain, WATCHDOG);
    assert!(fin.status.success(), "{:?}\n{}\n{}", fin.status, fin.stdout, fin.stderr);
    assert_domain_clean(&domain);
    check_mcap_against_csvs(tmp.path());
    // The kill, the exit and the late commands are in /log, the kill at its tick.
    let m = read_mcap(&tmp.path().join("run.mcap"));
    let logs: Vec<(u64, String)> = m.topics["/log"]
        .iter()
        .map(|(t, b)| (*t, foxglove::messages::Log::decode(b.as_slice()).unwrap().message))
        .collect();
    assert!(logs.iter().any(|(t, l)| *t == log_time_ns(60, 20.0) && l.contains("agent 2 killed")), "{logs:?}");
    assert!(logs.iter().any(|(_, l)| l.contains("agent 2 exited")), "{logs:?}");
    assert!(logs.iter().any(|(_, l)| l.contains("robot 2: command late")), "{logs:?}");

    let before = std::fs::read(tmp.path().join("run.mcap")).unwrap();
    std::fs::remove_file(tmp.path().join("run.mcap")).unwrap();
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    check_mcap_against_csvs(tmp.path());
    assert!(std::fs::read(tmp.path().join("run.mcap")).unwrap() == before, "launch report wrote another run.mcap");
    assert!(std::fs::read_dir(tmp.path()).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains(".tmp")));
}

#[test]
fn no_mcap_skips_it_in_the_run_and_in_the_report() {
    let _cpu = shared_cpu();
    let domain = unique_domain("nomcap");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let fin = launch(
        &["--mode", "lockstep", "--duration", "1", "--quiet", "--no-plots", "--no-mcap", "--out", out],
        &domain,
        WATCHDOG,
    );
    assert!(fin.status.success(), "{}", fin.stderr);
    assert_domain_clean(&domain);
    assert!(tmp.path().join("poses.csv").is_file() && !tmp.path().join("run.mcap").exists());
    let mut cmd = Command::new(bin("launch"));
    cmd.args(["report", out, "--no-plots", "--no-mcap"]);
    let r = Watched::spawn(cmd, "launch report --no-mcap").wait(WATCHDOG);
    assert!(r.status.success(), "{}", r.stderr);
    assert!(!tmp.path().join("run.mcap").exists());
}

#[test]
fn live_on_a_busy_address_fails_before_the_run_naming_it() {
    let _cpu = shared_cpu();
    let domain = unique_domain("livebusy");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let fin = launch(&["--live", &addr, "--quiet", "--out", out.to_str().unwrap()], &domain, WATCHDOG);
    assert_eq!(fin.status.code(), Some(2), "{}\n{}", fin.stdout, fin.stderr);
    assert!(fin.stderr.contains(&addr) && fin.stderr.contains("--live"), "{}", fin.stderr);
    assert!(!out.exists(), "a run folder was made");
    assert_domain_clean(&domain);
    drop(taken);
}

/// A `launch` whose stdout is read line by line; killed if the test ends first.
struct Running {
    child: Child,
    lines: std::sync::mpsc::Receiver<String>,
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_with_lines(args: &[&str], domain: &str) -> Running {
    let mut cmd = Command::new(bin("launch"));
    cmd.args(args).arg("--domain").arg(domain).stdout(Stdio::piped()).stderr(Stdio::null()).stdin(Stdio::null());
    let mut child = cmd.spawn().unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, lines) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    Running { child, lines }
}

/// Connects to `url` as a Foxglove client (subprotocol `foxglove.sdk.v1`), subscribes to `/tf`
/// and returns the first `count` `/tf` messages with their log times, and the server times heard.
fn receive_tf(url: &str, count: usize) -> (Vec<(u64, FrameTransforms)>, Vec<u64>) {
    let mut request = tungstenite::client::IntoClientRequest::into_client_request(url).unwrap();
    request.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, response) = tungstenite::connect(request).unwrap();
    assert_eq!(response.headers()["Sec-WebSocket-Protocol"], "foxglove.sdk.v1");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(15);
    let (mut subscribed, mut tf, mut times) = (false, Vec::new(), Vec::new());
    while tf.len() < count && Instant::now() < deadline {
        let msg = match ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => continue,
            Err(e) => panic!("websocket: {e}"),
        };
        match msg {
            tungstenite::Message::Text(text) => {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                let tf_channel = v["channels"].as_array().and_then(|c| c.iter().find(|c| c["topic"] == "/tf"));
                if let (false, Some(c)) = (subscribed, tf_channel) {
                    assert_eq!(c["schemaName"], "foxglove.FrameTransforms");
                    let sub =
                        serde_json::json!({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": c["id"]}]});
                    ws.send(tungstenite::Message::Text(sub.to_string().into())).unwrap();
                    subscribed = true;
                }
            }
            tungstenite::Message::Binary(b) if b.first() == Some(&1) => {
                assert_eq!(u32::from_le_bytes(b[1..5].try_into().unwrap()), 7);
                let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                tf.push((t, FrameTransforms::decode(&b[13..]).unwrap()));
            }
            tungstenite::Message::Binary(b) if b.first() == Some(&2) => {
                times.push(u64::from_le_bytes(b[1..9].try_into().unwrap()));
            }
            _ => {}
        }
    }
    let _ = ws.close(None);
    (tf, times)
}

#[test]
fn a_websocket_client_on_live_receives_tf_in_simulation_time() {
    let _cpu = shared_cpu();
    let domain = unique_domain("live");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let mut run =
        start_with_lines(&["--live", "127.0.0.1:0", "--duration", "6", "--quiet", "--no-plots", "--out", out], &domain);
    let line = run.lines.recv_timeout(Duration::from_secs(20)).expect("the launcher says where it listens");
    let url = line.split_whitespace().find(|w| w.starts_with("ws://")).unwrap_or_else(|| panic!("{line}")).to_string();

    let (tf, times) = receive_tf(&url, 10);
    assert!(tf.len() >= 10, "received {} /tf messages", tf.len());
    for w in tf.windows(2) {
        assert!(w[1].0 > w[0].0, "log times go forward: {} then {}", w[0].0, w[1].0);
    }
    for (t, msg) in &tf {
        assert_eq!(t % 50_000_000, 0, "log time {t} is a tick's k·dt");
        let children: Vec<_> = msg.transforms.iter().map(|x| x.child_frame_id.as_str()).collect();
        assert_eq!(children, ["robot_1", "robot_2", "robot_3"]);
    }
    assert!(!times.is_empty() && times.iter().all(|t| t % 50_000_000 == 0), "server time: {times:?}");

    let start = Instant::now();
    let status = loop {
        if let Some(s) = run.child.try_wait().unwrap() {
            break s;
        }
        assert!(start.elapsed() < WATCHDOG, "the live run did not end");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
    assert_domain_clean(&domain);
    assert!(tmp.path().join("run.mcap").is_file());
}

/// The `/log` entries of a run.mcap: (log time, name, message).
fn log_entries(m: &Mcap) -> Vec<(u64, String, String)> {
    m.topics["/log"]
        .iter()
        .map(|(t, b)| {
            let l = foxglove::messages::Log::decode(b.as_slice()).unwrap();
            (*t, l.name, l.message)
        })
        .collect()
}

#[test]
fn a_clean_run_logs_its_start_its_settling_and_its_end() {
    let _cpu = shared_cpu();
    let domain = unique_domain("mcaplog");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let fin = launch(&["--mode", "lockstep", "--quiet", "--no-plots", "--out", out], &domain, WATCHDOG);
    assert!(fin.status.success(), "{}", fin.stderr);
    assert_domain_clean(&domain);
    let s = summary(tmp.path());
    assert_eq!((s["complete"].as_bool(), s["late_commands"].as_u64()), (Some(true), Some(0)), "a clean run");
    let last = s["ticks"].as_u64().unwrap() - 1;
    let m = read_mcap(&tmp.path().join("run.mcap"));
    let logs = log_entries(&m);
    // Nothing went wrong: only the launcher's own entries, in order of time.
    assert!(logs.iter().all(|(_, name, _)| name == "launch"), "{logs:?}");
    assert!(logs.windows(2).all(|w| w[0].0 <= w[1].0), "{logs:?}");
    let (t0, _, start) = &logs[0];
    assert!(
        *t0 == 0 && start.starts_with("run started: scenario `paper-section-4`, 3 robots, lockstep mode"),
        "{logs:?}"
    );
    let (t_end, _, end) = logs.last().unwrap();
    assert_eq!(
        (*t_end, end.as_str()),
        (log_time_ns(last, 20.0), format!("run ended at tick {last} (t = 20.00 s): all {} ticks", last + 1).as_str())
    );
    // The default scenario settles: logged at the tick it did, as summary.json has it.
    let settled = s["settling_time_s"].as_f64().expect("the default scenario settles");
    let at = logs.iter().find(|(_, _, l)| l.starts_with("settled at t = ")).expect("a settled entry");
    assert_eq!(at.0, log_time_ns((settled * 20.0).round() as u64, 20.0), "{at:?}");
    assert!(at.2.starts_with(&format!("settled at t = {settled:.2} s")), "{at:?}");
    assert_eq!(logs.len(), 3, "{logs:?}");
}

#[test]
fn wall_log_times_start_at_the_runs_start_and_report_writes_them_again() {
    let _cpu = shared_cpu();
    let domain = unique_domain("walltime");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let before = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
    let args = ["--mode", "lockstep", "--duration", "2", "--log-time", "wall", "--quiet", "--no-plots", "--out", out];
    let fin = launch(&args, &domain, WATCHDOG);
    let after = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
    assert!(fin.status.success(), "{}", fin.stderr);
    assert_domain_clean(&domain);
    let path = tmp.path().join("run.mcap");
    let m = read_mcap(&path);
    assert_eq!(m.metadata["run"]["log_time"], "wall");
    let origin: u64 = m.metadata["run"]["log_time_origin_ns"].parse().unwrap();
    assert!((before..=after).contains(&origin), "origin {origin} not within the run ({before}..{after})");
    // Tick 0 is logged at the wall-clock time it was sent, not when the header was written
    // (the processes started in between, 0.66 s on a quiet machine).
    let rec = launch::run_folder::recording::read_recording(&tmp.path().join("run.bin")).unwrap();
    let launch::run_folder::recording::LogTime::Wall { wall_ns, monotonic_ns } = rec.header.log_time else {
        panic!("a wall run's header says {:?}", rec.header.log_time)
    };
    assert_eq!(origin, wall_ns + (rec.frames[0].timing.tick_sent_ns - monotonic_ns));
    assert!(origin > wall_ns, "tick 0 went out after the header was written");
    for topic in ["/tf", "/formation", "/errors", "/wheels"] {
        let msgs = &m.topics[topic];
        assert_eq!(msgs.len(), 41, "{topic}");
        for (k, (t, _)) in msgs.iter().enumerate() {
            assert_eq!(*t, origin + log_time_ns(k as u64, 20.0), "{topic}: tick {k}");
        }
    }
    let tf = FrameTransforms::decode(m.topics["/tf"][40].1.as_slice()).unwrap();
    assert_eq!(tf.transforms[0].timestamp.unwrap().total_nanos(), origin + 2_000_000_000);
    let logs = log_entries(&m);
    assert_eq!(logs[0].0, origin);
    assert_eq!(logs.last().unwrap().0, origin + 2_000_000_000);
    // launch report: the same bytes, wall-clock times and all.
    let written = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    let r = report(tmp.path());
    assert!(r.status.success(), "{}", r.stderr);
    assert!(std::fs::read(&path).unwrap() == written, "launch report wrote another run.mcap");
}

#[test]
fn a_client_that_never_reads_neither_holds_the_launcher_nor_its_files() {
    let _cpu = shared_cpu();
    let domain = unique_domain("noread");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let mut run = Timed::start(&["--live", "127.0.0.1:0", "--duration", "10", "--no-plots", "--out", out], &domain);
    let url = run.url();
    let mut client = Client::connect(&url, "foxglove.sdk.v1", "foxglove.sdk.v1");
    client.subscribe_all();
    client.stop_reading();
    let (last_tick, _) = run.wait_for("with the last tick", |l| l.trim_start().starts_with("tick    200/200"));
    let (status, ended) = run.exit();
    let after = ended.duration_since(last_tick);
    assert!(status.success(), "{status:?}: {:?}", run.seen);
    eprintln!("the launcher ended {after:?} after its last tick");
    assert!(after < Duration::from_secs(2), "the launcher ended {after:?} after its last tick");
    // It was dropped during the run, having read nothing for 5 s.
    assert!(run.said("dropped: it answered no ping for 5 s"), "{:?}", run.seen);
    assert_domain_clean(&domain);
    assert_run_folder_written(tmp.path());
    drop(client);
}

/// The launcher's stop never waits on a client that stopped reading (the SDK's server waited
/// without limit: SIGINT was ignored). Not a timing test: under load the folder alone may take
/// seconds; what would fail is a stop that waits for the client (then the live view says that it
/// did not stop in time) or never ends.
#[test]
fn sigint_with_a_client_that_never_reads_exits_130_without_waiting_for_it() {
    let _cpu = shared_cpu();
    let domain = unique_domain("noreadint");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    // Long, so that only the SIGINT below can end it. (A 10 s run once ended complete: the SIGINT
    // had cut no sleep of the tick loop short, and the loop did not ask; it now asks every tick,
    // docs/supervision.md "Signals".)
    let mut run = Timed::start(&["--live", "127.0.0.1:0", "--duration", "120", "--no-plots", "--out", out], &domain);
    let url = run.url();
    let mut client = Client::connect(&url, "foxglove.sdk.v1", "foxglove.sdk.v1");
    client.subscribe_all();
    client.stop_reading();
    // Silent long enough to count as not reading at the stop, not yet long enough to be dropped.
    std::thread::sleep(Duration::from_millis(3500));
    assert!(!run.said("dropped"), "{:?}", run.seen);
    let sent = Instant::now();
    signal(run.child.id(), libc::SIGINT);
    let (status, ended) = run.exit();
    let after = ended.duration_since(sent);
    assert_eq!(status.code(), Some(130), "{status:?}: {:?}", run.seen);
    eprintln!("the launcher ended {after:?} after SIGINT");
    let said: Vec<String> = run.seen.iter().map(|(t, l)| format!("{:+.3} s {l}", secs_since(sent, *t))).collect();
    assert!(!run.said("did not stop"), "the live view's stop waited for the client: {said:#?}");
    assert!(
        after < crate::faults::STOP_BOUND + Duration::from_secs(5),
        "the launcher ended {after:?} after SIGINT: {said:#?}"
    );
    assert!(run.said("interrupted"), "{said:#?}");
    assert_domain_clean(&domain);
    assert_run_folder_written(tmp.path());
    let s = summary(tmp.path());
    assert_eq!(s["complete"], false);
    drop(client);
}

#[test]
fn a_client_offering_only_foxglove_websocket_v1_receives_every_channel() {
    let _cpu = shared_cpu();
    let domain = unique_domain("wsv1");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let mut run =
        Timed::start(&["--live", "127.0.0.1:0", "--duration", "2", "--quiet", "--no-plots", "--out", out], &domain);
    let url = run.url();
    let mut client = Client::connect(&url, "foxglove.websocket.v1", "foxglove.websocket.v1");
    client.subscribe_all();
    client.read_until_closed(Duration::from_secs(30));
    let topics: Vec<_> = client.topics.values().map(String::as_str).collect();
    assert_eq!(topics, ["/tf", "/formation", "/errors", "/wheels", "/log"]);
    for topic in &topics {
        assert!(client.got.get(*topic).is_some_and(|m| !m.is_empty()), "nothing on {topic}");
    }
    let scene = foxglove::messages::SceneUpdate::decode(client.got["/formation"][0].1.as_slice()).unwrap();
    assert!(scene.entities.iter().any(|e| e.id == "edges"));
    let (status, _) = run.exit();
    assert!(status.success(), "{status:?}");
    assert_domain_clean(&domain);
}

#[test]
fn every_reading_client_gets_the_last_tick_in_ten_runs() {
    let _cpu = shared_cpu();
    for run_no in 0..10 {
        let domain = unique_domain("lasttick");
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().to_str().unwrap();
        let mut run =
            Timed::start(&["--live", "127.0.0.1:0", "--duration", "1", "--quiet", "--no-plots", "--out", out], &domain);
        let url = run.url();
        let mut clients = [
            Client::connect(&url, "foxglove.sdk.v1", "foxglove.sdk.v1"),
            Client::connect(&url, "foxglove.websocket.v1, foxglove.sdk.v1", "foxglove.sdk.v1"),
        ];
        clients.iter_mut().for_each(Client::subscribe_all);
        for c in &mut clients {
            c.read_until_closed(Duration::from_secs(30));
        }
        let (status, _) = run.exit();
        assert!(status.success(), "run {run_no}: {status:?}");
        assert_domain_clean(&domain);
        for (i, c) in clients.iter().enumerate() {
            let ticks = c.error_ticks();
            assert_eq!(ticks.last(), Some(&20), "run {run_no}, client {i}: /errors ticks {ticks:?}");
            assert!(ticks.windows(2).all(|w| w[0] < w[1]), "run {run_no}, client {i}: {ticks:?}");
            let tf = c.got["/tf"].last().unwrap().0;
            assert_eq!((tf, c.times.last().copied()), (log_time_ns(20, 20.0), Some(tf)), "run {run_no}, client {i}");
            let logs = c.log_lines();
            assert!(
                logs.last().is_some_and(|l| l.starts_with("run ended at tick 20")),
                "run {run_no}, client {i}: {logs:?}"
            );
        }
    }
}

/// Seconds from `from` to `t`, negative if `t` came first.
fn secs_since(from: Instant, t: Instant) -> f64 {
    if t >= from { t.duration_since(from).as_secs_f64() } else { -from.duration_since(t).as_secs_f64() }
}
