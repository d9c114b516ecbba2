//! The live view under hostile clients (issue 26, items 6 and 7): a flood of connections that
//! never handshake is capped (the rest closed at once) and the run keeps every file of its folder;
//! a client that never reads but sends pongs of its own is dropped as one that answers no ping.

use crate::live_support::*;
use std::io::Read;
use std::time::{Duration, Instant};
use tests::*;

#[test]
fn a_flood_of_connections_is_capped_and_the_run_keeps_its_folder() {
    let _cpu = shared_cpu();
    let domain = unique_domain("flood");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let mut run = Timed::start(&["--live", "127.0.0.1:0", "--duration", "4", "--no-plots", "--out", out], &domain);
    let url = run.url();
    let addr = url.trim_start_matches("ws://").trim_end_matches('/').to_string();
    // 300 connections that never handshake, held open; the server holds at most 64 at once.
    let mut held = Vec::new();
    for _ in 0..300 {
        if let Ok(s) = std::net::TcpStream::connect(&addr) {
            s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
            held.push(s);
        }
    }
    // Those over the cap are closed at once: their read ends (EOF or reset) well before the 5 s
    // a pending handshake is given.
    let start = Instant::now();
    let mut closed = vec![false; held.len()];
    while start.elapsed() < Duration::from_secs(3) && closed.iter().filter(|c| **c).count() < 300 - 64 {
        for (s, c) in held.iter_mut().zip(closed.iter_mut()).filter(|(_, c)| !**c) {
            let mut buf = [0u8; 16];
            match s.read(&mut buf) {
                Ok(0) => *c = true,
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => *c = true,
                _ => {}
            }
        }
    }
    let n = closed.iter().filter(|c| **c).count();
    assert!(n >= 300 - 64, "{n} of {} connections closed within {:?}", held.len(), start.elapsed());
    let (status, _) = run.exit();
    assert!(status.success(), "{status:?}: {:?}", run.seen);
    drop(held);
    assert_domain_clean(&domain);
    assert_run_folder_written(tmp.path());
}

#[test]
fn a_client_that_never_reads_is_dropped_whatever_pongs_it_sends() {
    let _cpu = shared_cpu();
    let domain = unique_domain("pongs");
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().to_str().unwrap();
    let mut run = Timed::start(&["--live", "127.0.0.1:0", "--duration", "10", "--no-plots", "--out", out], &domain);
    let url = run.url();
    let mut client = Client::connect(&url, "foxglove.sdk.v1", "foxglove.sdk.v1");
    client.subscribe_all();
    client.stop_reading();
    // Unsolicited pongs, five a second, until the server drops it (or the run ends).
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let pinger = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut k = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let payload = k.to_le_bytes().to_vec();
                if client.ws.send(tungstenite::Message::Pong(payload.into())).is_err() {
                    break;
                }
                k += 1;
                std::thread::sleep(Duration::from_millis(200));
            }
        })
    };
    let (_, line) = run.wait_for("saying the client was dropped", |l| l.contains("dropped"));
    assert!(line.contains("answered no ping for 5 s"), "{line}");
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let (status, _) = run.exit();
    assert!(status.success(), "{status:?}: {:?}", run.seen);
    pinger.join().unwrap();
    assert_domain_clean(&domain);
    assert_run_folder_written(tmp.path());
}
