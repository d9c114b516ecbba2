//! Foxglove across real processes: `run.mcap` read back with the `mcap` crate and checked against
//! `poses.csv` and `errors.csv` to the last bit (and written again by `launch report`), `--no-mcap`,
//! a WebSocket client on `--live` receiving `/tf`, and `--live` on a busy address.
// Tests: a failed unwrap is a failed test, with its message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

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
fn check_mcap_against_csvs(dir: &Path) {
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
