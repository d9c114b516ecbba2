//! What the tests of agents on other hosts share: key and users files, the bridge and launcher
//! command lines, waits, the recording's command sources, and a hostile Zenoh client.
// Not every helper is used by both of the modules that include it.
#![allow(dead_code)]

use messages::plant_to_launch::CommandSource;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use tests::*;

pub const WATCHDOG: Duration = Duration::from_secs(120);

/// A key file of mode 600 in `dir` (so a test's run folder is `dir/run`: `--out` takes no folder
/// that holds other files).
pub fn key_file(dir: &Path, name: &str, password: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, format!("formation:{password}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p
}

/// A key file `USER:PASSWORD` of mode 600 for one host of a users file.
pub fn user_key_file(dir: &Path, name: &str, user: &str, password: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, format!("{user}:{password}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p
}

/// A users file of mode 600: one line `USER:PASSWORD:ROBOTS` per `(user, password, robots)`.
pub fn users_file(dir: &Path, name: &str, users: &[(&str, &str, &str)]) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    let text: String = users.iter().map(|(u, pw, r)| format!("{u}:{pw}:{r}\n")).collect();
    std::fs::write(&p, format!("# who may join the run\n{text}")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p
}

/// A loopback TCP port nobody listens on now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// `bridge --domain DOMAIN --connect ENDPOINT --key-file KEY --host HOST`, as a user types it on
/// the agents' host (prefixed by `prefix`, for example `ip netns exec NS`).
pub fn start_bridge(prefix: &[&str], domain: &str, endpoint: &str, key: &Path, host: &str, extra: &[&str]) -> Watched {
    let bridge = bin("bridge");
    let mut argv: Vec<String> = prefix.iter().map(|s| s.to_string()).collect();
    argv.push(bridge.display().to_string());
    argv.extend(["--domain", domain, "--connect", endpoint, "--key-file"].map(String::from));
    argv.push(key.display().to_string());
    argv.extend(["--host", host, "--join-timeout", "20"].map(String::from));
    argv.extend(extra.iter().map(|s| s.to_string()));
    let mut cmd = Command::new(&argv[0]);
    cmd.args(&argv[1..]);
    Watched::spawn(cmd, &format!("bridge --domain {domain}"))
}

pub fn start_agent_in(prefix: &[&str], id: u32, domain: &str) -> Watched {
    if prefix.is_empty() {
        return start_agent(id, domain);
    }
    let mut cmd = Command::new(prefix[0]);
    cmd.args(&prefix[1..]).arg(bin("agent")).arg("--id").arg(id.to_string()).arg("--domain").arg(domain);
    Watched::spawn(cmd, &format!("agent --id {id}"))
}

/// The launcher's arguments for a run whose agents `remote` join through a bridge on `endpoint`.
pub fn remote_args<'a>(
    mode: &'a str,
    duration: &'a str,
    remote: &'a str,
    endpoint: &'a str,
    key: &'a Path,
    out: &'a Path,
) -> Vec<String> {
    [
        "--mode",
        mode,
        "--duration",
        duration,
        "--quiet",
        "--no-plots",
        "--remote",
        remote,
        "--listen",
        endpoint,
        "--key-file",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([key.display().to_string(), "--join-timeout".into(), "20".into(), "--out".into(), out.display().to_string()])
    .collect()
}

/// Waits until the run's host stands in for remote agents `ids` (they joined through the bridge).
pub fn wait_joined(domain: &str, ids: &[u32]) {
    let joined = || {
        let nodes = ipc::list_nodes(&ipc::Domain::new(domain).unwrap()).unwrap_or_default();
        ids.iter().all(|id| nodes.iter().any(|n| n.alive && n.name == format!("agent-{id}")))
    };
    assert!(wait_until(Duration::from_secs(30), joined), "agents {ids:?} did not join the run in {domain}");
    std::thread::sleep(Duration::from_millis(300));
}

pub fn ok(f: &Finished, what: &str) {
    assert!(f.status.success(), "{what} failed: {:?}\nstdout:\n{}\nstderr:\n{}", f.status, f.stdout, f.stderr);
}

/// The ticks whose command was not fresh.
pub fn not_fresh(s: &[CommandSource]) -> Vec<(usize, CommandSource)> {
    s.iter().enumerate().filter(|(_, s)| **s != CommandSource::Fresh).map(|(k, s)| (k, *s)).collect()
}

pub fn sources(dir: &Path, robot: usize) -> Vec<CommandSource> {
    let rec = launch::run_folder::recording::read_recording(&dir.join("run.bin")).expect("run.bin reads");
    rec.frames.iter().map(|f| f.robots[robot - 1].source()).collect()
}

/// A local lockstep run, for comparison.
pub fn local_lockstep(out: &Path, duration: &str) {
    let domain = unique_domain("local");
    let args = ["--mode", "lockstep", "--duration", duration, "--quiet", "--no-plots", "--out", out.to_str().unwrap()];
    ok(&launch(&args, &domain, WATCHDOG), "local run");
    assert_domain_clean(&domain);
}

/// A run with agents 2 and 3 behind a bridge in domain B; returns the launcher's and the bridge's
/// output.
pub fn remote_run(mode: &str, duration: &str, out: &Path, key: &Path) -> (Finished, Finished) {
    let (a, b) = (unique_domain("hostA"), unique_domain("hostB"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let args = remote_args(mode, duration, "2,3", &endpoint, key, out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    let bridge = start_bridge(&[], &b, &endpoint, key, "hostb", &[]);
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    let launched = run.wait(WATCHDOG);
    let bridged = bridge.wait(Duration::from_secs(30));
    for a in agents {
        ok(&a.wait(Duration::from_secs(30)), "remote agent");
    }
    assert_domain_clean(&a);
    assert_domain_clean(&b);
    (launched, bridged)
}

/// A Zenoh client of the run's host that holds the run's key (or a wrong one), written here as a
/// hostile key holder would: it speaks the bridge's key expressions directly.
pub mod hostile {
    use std::time::Duration;
    use zenoh::Wait;

    /// A client session to `endpoint` as user `formation`; `None` when the handshake fails.
    pub fn open(endpoint: &str, password: &str) -> Option<zenoh::Session> {
        open_as(endpoint, "formation", password)
    }

    /// A client session to `endpoint` with `USER:PASSWORD`; `None` when the handshake fails.
    pub fn open_as(endpoint: &str, user: &str, password: &str) -> Option<zenoh::Session> {
        open_with(endpoint, user, password, serde_json::json!({}))
    }

    /// As [`open`], a client that waits up to 60 s for room in its send queue rather than close
    /// its link after Zenoh's 5 s (to send messages of 100 MB through).
    pub fn open_patient(endpoint: &str, password: &str) -> Option<zenoh::Session> {
        let block = serde_json::json!({ "wait_before_close": 60_000_000 });
        let link = serde_json::json!({ "tx": { "queue": { "congestion_control": { "block": block } } } });
        open_with(endpoint, "formation", password, link)
    }

    fn open_with(endpoint: &str, user: &str, password: &str, link: serde_json::Value) -> Option<zenoh::Session> {
        let mut cfg = zenoh::Config::default();
        let json = serde_json::json!({
            "mode": "client",
            "connect": { "endpoints": [endpoint], "timeout_ms": 0, "exit_on_failure": true },
            "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
            "transport": {
                "unicast": { "open_timeout": 3000 },
                "auth": { "usrpwd": { "user": user, "password": password } },
                "link": link,
            },
        });
        for (k, v) in json.as_object().unwrap() {
            cfg.insert_json5(k, &v.to_string()).unwrap();
        }
        zenoh::open(cfg).wait().ok()
    }

    pub fn put(s: &zenoh::Session, key: &str, payload: Vec<u8>) {
        let _ = s.put(key, payload).wait();
    }

    /// What the session saw and did.
    #[derive(Debug, Default)]
    pub struct Report {
        /// Robot 2's token of the real host B: (host, instance).
        pub victim: Option<(String, String)>,
        pub sensing_seen: u64,
        pub attacks: u64,
    }

    pub const MARKER: f64 = 0.0123;

    /// Robot 2's command for `tick` with the [`MARKER`] wheel speeds, untagged.
    pub fn marker_command(tick: u64) -> messages::agent_to_plant::WheelCommand {
        messages::agent_to_plant::WheelCommand {
            tick,
            robot_id: 2,
            _reserved: 0,
            wheels: messages::WheelSpeeds::new(MARKER, -MARKER),
            sensing_sent_ns: 1,
            sensing_received_ns: 2,
            sent_ns: 3,
        }
    }

    /// A queryable on the run's key that answers with junk, as the run's host would answer.
    pub fn fake_run(s: &zenoh::Session) -> zenoh::query::Queryable<()> {
        s.declare_queryable("formation/run")
            .callback(|q| {
                let _ = q.reply("formation/run", vec![7u8; 120]).wait();
            })
            .wait()
            .unwrap()
    }

    /// Until `stop` or `limit`: declares a fake run queryable and a token for robot 2 of a made-up
    /// instance at once, then, for every sensing sample it sees of robot 2 (at most 2000), answers
    /// it with a command of its own under B's host and instance, forges sensing for B (stop = 1,
    /// tick 2^64 - 1) and the end of the run for B.
    pub fn attack(s: zenoh::Session, stop: &std::sync::atomic::AtomicBool, limit: Duration) -> Report {
        use std::sync::atomic::Ordering;
        let start = std::time::Instant::now();
        let mut r = Report::default();
        let _fake_run = fake_run(&s);
        let _squat = s
            .liveliness()
            .declare_token("formation/agent/2/hostb/00000000deadbeef/4242/0123456789abcdef")
            .wait()
            .unwrap();
        let tokens = s.liveliness().declare_subscriber("formation/agent/2/**").history(true).wait().unwrap();
        // Into a small queue that drops when full: its own forged sensing comes back to it, and a
        // full FIFO handler would block its own puts.
        let (tx, sensing) = std::sync::mpsc::sync_channel::<zenoh::sample::Sample>(64);
        let _sensing = s
            .declare_subscriber("formation/sensing/**")
            .callback(move |sample| {
                let _ = tx.try_send(sample);
            })
            .wait()
            .unwrap();
        let mut last_tick: Option<u64> = None;
        while !stop.load(Ordering::Relaxed) && start.elapsed() < limit && r.sensing_seen < 2000 {
            while let Ok(Some(t)) = tokens.try_recv() {
                let parts: Vec<&str> = t.key_expr().as_str().split('/').collect();
                if parts.len() == 7 && parts[4] != "00000000deadbeef" {
                    r.victim = Some((parts[3].to_string(), parts[4].to_string()));
                }
            }
            let Ok(sample) = sensing.recv_timeout(Duration::from_millis(50)) else {
                continue;
            };
            let Some((host, instance)) = r.victim.clone() else {
                continue;
            };
            let bytes = sample.payload().to_bytes();
            // Its own forged samples come back to it (their tag is all 1s): answered once each
            // tick of the run's host only.
            if bytes.len() < 16 || bytes[bytes.len() - 16..].iter().all(|b| *b == 1) {
                continue;
            }
            // The sample without its tag: the hostile reads it, it cannot seal its own.
            let Ok(seen) = bridge::wire::decode_sensing(&bytes[..bytes.len() - 16], 2, None) else {
                continue;
            };
            if last_tick.is_some_and(|t| seen.tick <= t) {
                continue;
            }
            last_tick = Some(seen.tick);
            r.sensing_seen += 1;
            let command = marker_command(seen.tick);
            let bare = bridge::wire::encode_command(&command);
            let mut tagged = bare.clone();
            tagged.extend_from_slice(&[0u8; 16]);
            let command_key = format!("formation/command/2/{host}/{instance}");
            put(&s, &command_key, tagged);
            put(&s, &command_key, bare);
            let sensing_key = format!("formation/sensing/2/{instance}");
            for (tick, stop) in [(seen.tick + 1, 1), (u64::MAX, 0)] {
                let forged = messages::plant_to_agent::Sensing { tick, stop, ..seen };
                let mut b = bridge::wire::encode_sensing(&forged);
                b.extend_from_slice(&[1u8; 16]);
                put(&s, &sensing_key, b);
            }
            put(&s, &format!("formation/end/{instance}"), b"stop\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0".to_vec());
            put(&s, "formation/end", b"stop".to_vec());
            r.attacks += 1;
        }
        let _ = s.close().wait();
        r
    }

    /// What a blind attacker saw and did.
    #[derive(Debug, Default)]
    pub struct BlindReport {
        /// Sensing samples seen, of robot 2 and of robot 3.
        pub sensing_seen: [u64; 2],
        /// Robot 2's owner token (its host and instance), once the run's host declared it.
        pub victim: Option<(String, String)>,
        /// Rounds of forged messages sent, and of them after it saw the victim.
        pub attacks: u64,
        pub attacks_on_victim: u64,
    }

    /// A key holder of a users file who may drive robot 3 only, going for robot 2: until `stop`
    /// or `limit`, it answers the question for the run, squats robot 2's agent token and forges an
    /// owner token for it, and every 20 ms (at most 5000 times) sends robot 2 a command, forged
    /// sensing (stop = 1, tick 2^64 - 1) and an end of the run, under a made-up instance and,
    /// once robot 2's owner token shows it, under the instance of the host that drives it.
    pub fn blind(s: zenoh::Session, stop: &std::sync::atomic::AtomicBool, limit: Duration) -> BlindReport {
        use std::sync::Arc;
        use std::sync::atomic::{AtomicU64, Ordering};
        let start = std::time::Instant::now();
        let mut r = BlindReport::default();
        let _fake_run = fake_run(&s);
        let made_up = "00000000deadbeef";
        let _squat = s
            .liveliness()
            .declare_token(format!("formation/agent/2/hostc/{made_up}/4242/0123456789abcdef"))
            .wait()
            .unwrap();
        let _owner = s
            .liveliness()
            .declare_token(format!("formation/owner/2/hostc/{made_up}/4242/0123456789abcdef"))
            .wait()
            .unwrap();
        let owners = s.liveliness().declare_subscriber("formation/owner/2/**").history(true).wait().unwrap();
        let seen = Arc::new([AtomicU64::new(0), AtomicU64::new(0)]);
        let _sensing = {
            let seen = seen.clone();
            s.declare_subscriber("formation/sensing/**")
                .callback(move |sample| {
                    let key = sample.key_expr().as_str();
                    // Its own puts come back to it locally: they carry no tag of the run's host.
                    let bytes = sample.payload().to_bytes();
                    if bytes.len() >= 16 && bytes[bytes.len() - 16..].iter().all(|b| *b == 1) {
                        return;
                    }
                    if key.starts_with("formation/sensing/2/") {
                        seen[0].fetch_add(1, Ordering::Relaxed);
                    } else if key.starts_with("formation/sensing/3/") {
                        seen[1].fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .unwrap()
        };
        while !stop.load(Ordering::Relaxed) && start.elapsed() < limit && r.attacks < 5000 {
            while let Ok(Some(t)) = owners.try_recv() {
                let parts: Vec<&str> = t.key_expr().as_str().split('/').collect();
                if parts.len() == 7 && parts[4] != made_up {
                    r.victim = Some((parts[3].to_string(), parts[4].to_string()));
                }
            }
            let mut targets = vec![("hostb".to_string(), made_up.to_string())];
            targets.extend(r.victim.clone());
            for (host, instance) in &targets {
                let command = marker_command(0);
                let mut bytes = bridge::wire::encode_command(&command);
                bytes.extend_from_slice(&[0u8; 16]);
                put(&s, &format!("formation/command/2/{host}/{instance}"), bytes);
                for (tick, stop) in [(1, 1), (u64::MAX, 0)] {
                    let forged = messages::plant_to_agent::Sensing {
                        tick,
                        time_s: 0.0,
                        robot_id: 2,
                        neighbour_count: 0,
                        pose: messages::Pose { x_m: 0.0, y_m: 0.0, theta_rad: 0.0 },
                        neighbours: [messages::plant_to_agent::Neighbour::default(); messages::MAX_NEIGHBOURS],
                        heading_rad: 0.0,
                        sent_ns: 1,
                        stop,
                        frame: 0,
                        _reserved: [0; 6],
                    };
                    let mut b = bridge::wire::encode_sensing(&forged);
                    b.extend_from_slice(&[1u8; 16]);
                    put(&s, &format!("formation/sensing/2/{instance}"), b);
                }
                put(&s, &format!("formation/end/{instance}"), b"stop\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0".to_vec());
            }
            r.attacks += 1;
            r.attacks_on_victim += u64::from(r.victim.is_some());
            std::thread::sleep(Duration::from_millis(20));
        }
        r.sensing_seen = [seen[0].load(Ordering::Relaxed), seen[1].load(Ordering::Relaxed)];
        let _ = s.close().wait();
        r
    }
}

/// Two network namespaces joined by a veth pair; removed when dropped.
pub struct Netns {
    pub names: [String; 2],
}

impl Netns {
    pub const ADDRS: [&'static str; 2] = ["10.213.7.1", "10.213.7.2"];

    fn ip(args: &[&str]) -> Result<(), String> {
        let out = Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
        if out.status.success() { Ok(()) } else { Err(String::from_utf8_lossy(&out.stderr).trim().to_string()) }
    }

    /// `None` where `ip netns` is not permitted (not root, no iproute2).
    pub fn create(tag: &str) -> Option<Self> {
        let names = [format!("fa{tag}"), format!("fb{tag}")];
        if let Err(e) = Self::ip(&["netns", "add", &names[0]]) {
            println!("skipped: `ip netns add` is not permitted here ({e})");
            return None;
        }
        let me = Self { names };
        let [na, nb] = &me.names;
        let (va, vb) = (format!("va{tag}"), format!("vb{tag}"));
        let steps: Vec<Vec<String>> = vec![
            vec!["netns".into(), "add".into(), nb.clone()],
            vec![
                "link".into(),
                "add".into(),
                va.clone(),
                "type".into(),
                "veth".into(),
                "peer".into(),
                "name".into(),
                vb.clone(),
            ],
            vec!["link".into(), "set".into(), va.clone(), "netns".into(), na.clone()],
            vec!["link".into(), "set".into(), vb.clone(), "netns".into(), nb.clone()],
        ];
        for s in steps {
            let s: Vec<&str> = s.iter().map(String::as_str).collect();
            Self::ip(&s).expect("set up the veth pair");
        }
        for (ns, (v, addr)) in [na, nb].into_iter().zip([(&va, Self::ADDRS[0]), (&vb, Self::ADDRS[1])]) {
            let cidr = format!("{addr}/30");
            Self::ip(&["-n", ns, "addr", "add", &cidr, "dev", v]).expect("address");
            Self::ip(&["-n", ns, "link", "set", v, "up"]).expect("link up");
            Self::ip(&["-n", ns, "link", "set", "lo", "up"]).expect("lo up");
        }
        Some(me)
    }

    pub fn prefix(&self, i: usize) -> [&str; 4] {
        ["ip", "netns", "exec", self.names[i].as_str()]
    }

    /// Sets host B's end of the link down or up: host B goes silent, or speaks again.
    pub fn link_b(&self, tag: &str, up: bool) {
        let v = format!("vb{tag}");
        Self::ip(&["-n", &self.names[1], "link", "set", &v, if up { "up" } else { "down" }]).expect("link state");
    }

    /// Sets host A's end of the link down or up.
    pub fn link(&self, tag: &str, up: bool) {
        let v = format!("va{tag}");
        Self::ip(&["-n", &self.names[0], "link", "set", &v, if up { "up" } else { "down" }]).expect("link state");
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for n in &self.names {
            let _ = Self::ip(&["netns", "del", n]);
        }
    }
}

/// The run's host's name as the launcher's serving bridge takes it (the system's).
pub fn this_host() -> String {
    bridge::net::default_host()
}
