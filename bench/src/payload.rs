//! The payload sweep: one hop between two processes, event-driven as the system runs, from 64 B to
//! 4 MB (a camera frame), iceoryx2 zero-copy against the baseline (a Unix stream socket carrying
//! bincode). The sender fills the payload (untimed, as a camera would), stamps CLOCK_MONOTONIC
//! into its first 8 bytes and sends; the receiving process takes the difference on arrival and
//! sends it back as the acknowledgement that releases the next message.

use super::sockets::{Transport, socket_dir};
use crate::error::BenchError;
use ipc::Domain;
use ipc::monotonic_ns;
use ipc::{self, Ipc, Wake};
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::Duration;

const PAYLOAD: &str = "bench/payload";
const ACK: &str = "bench/ack";
const TIMEOUT: Duration = Duration::from_secs(10);

/// The send stamp in the first 8 bytes of a payload (0 if it is shorter).
fn stamp(payload: &[u8]) -> u64 {
    payload.get(..8).and_then(|b| b.try_into().ok()).map_or(0, u64::from_le_bytes)
}

fn err(what: impl Into<String>) -> BenchError {
    BenchError::Failed { what: what.into() }
}

fn iox<E: std::error::Error + Send + Sync + 'static>(what: &'static str) -> impl FnOnce(E) -> BenchError {
    move |e| BenchError::from(ipc::iox(what)(e))
}

struct IoxEnds {
    payload: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ()>,
    payload_event: iceoryx2::service::port_factory::event::PortFactory<Ipc>,
    ack: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, u64, ()>,
    ack_event: iceoryx2::service::port_factory::event::PortFactory<Ipc>,
}

/// The payload sweep's node as iceoryx2's own type: it builds its services itself (socket events,
/// as the sweep always measured).
fn socket_node(node: &ipc::IpcNode) -> Result<&iceoryx2::prelude::Node<Ipc>, BenchError> {
    node.socket().ok_or_else(|| BenchError::Failed { what: "the payload sweep needs a socket-event node".into() })
}

fn iox_services(node: &iceoryx2::prelude::Node<Ipc>) -> Result<IoxEnds, BenchError> {
    let name =
        |n: &str| -> Result<iceoryx2::prelude::ServiceName, BenchError> { n.try_into().map_err(iox("service name")) };
    Ok(IoxEnds {
        payload: node
            .service_builder(&name(PAYLOAD)?)
            .publish_subscribe::<[u8]>()
            .max_publishers(1)
            .max_subscribers(1)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .open_or_create()
            .map_err(iox("open the payload service"))?,
        payload_event: node.service_builder(&name(PAYLOAD)?).event().open_or_create().map_err(iox("payload event"))?,
        ack: node
            .service_builder(&name(ACK)?)
            .publish_subscribe::<u64>()
            .open_or_create()
            .map_err(iox("ack service"))?,
        ack_event: node.service_builder(&name(ACK)?).event().open_or_create().map_err(iox("ack event"))?,
    })
}

/// Pins the calling thread to `cpu`; returns the mask it had, to restore with [`restore_cpus`].
/// The payload sweep pins its two processes to different cores (when there are two), for both
/// transports alike, so that a hop measures the transport and not where the scheduler woke the
/// receiver.
pub fn pin_to(cpu: usize) -> Option<libc::cpu_set_t> {
    if std::thread::available_parallelism().map_or(1, |n| n.get()) < 2 {
        return None;
    }
    // SAFETY: cpu_set_t is plain data; sched_{get,set}affinity on the calling thread (pid 0).
    unsafe {
        let mut old: libc::cpu_set_t = std::mem::zeroed();
        libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut old);
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        Some(old)
    }
}

pub fn restore_cpus(old: Option<libc::cpu_set_t>) {
    if let Some(old) = old {
        // SAFETY: restores a mask sched_getaffinity gave us.
        unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &old) };
    }
}

fn payload_socket(domain: &Domain) -> std::path::PathBuf {
    socket_dir(domain).join("payload.sock")
}

/// Sends `warmup + count` payloads of `bytes` to a `bench-peer` process; returns the `count`
/// one-way latencies, ns.
pub fn sweep_point(
    transport: Transport,
    bytes: usize,
    warmup: usize,
    count: usize,
    domain: &Domain,
    bins: &Path,
) -> Result<Vec<u64>, BenchError> {
    let total = warmup + count;
    let spawn = || {
        let mut cmd = std::process::Command::new(bins.join("bench"));
        cmd.args(["peer", "--transport", transport.as_str(), "--domain", domain.as_str()]);
        cmd.args(["--count", &total.to_string()]);
        cmd.spawn().map_err(|e| err(format!("cannot start the bench peer: {e}")))
    };
    let mut buf = vec![0u8; bytes.max(8)];
    for (i, b) in buf.iter_mut().enumerate() {
        *b = i as u8;
    }
    let mut out = Vec::with_capacity(count);
    let pinned = pin_to(0);
    let result = sweep(transport, bytes, warmup, total, domain, &mut buf, &mut out, spawn);
    restore_cpus(pinned);
    result.map(|()| out)
}

#[allow(clippy::too_many_arguments)]
fn sweep(
    transport: Transport,
    bytes: usize,
    warmup: usize,
    total: usize,
    domain: &Domain,
    buf: &mut [u8],
    out: &mut Vec<u64>,
    spawn: impl Fn() -> Result<std::process::Child, BenchError>,
) -> Result<(), BenchError> {
    match transport {
        Transport::Iceoryx2 => sweep_iceoryx2(bytes, warmup, total, domain, buf, out, spawn),
        _ => sweep_baseline(bytes, warmup, total, domain, buf, out, spawn),
    }
}

/// The payload sweep over iceoryx2: loaned slices, an ack per message.
#[allow(clippy::too_many_arguments)]
fn sweep_iceoryx2(
    bytes: usize,
    warmup: usize,
    total: usize,
    domain: &Domain,
    buf: &mut [u8],
    out: &mut Vec<u64>,
    spawn: impl Fn() -> Result<std::process::Child, BenchError>,
) -> Result<(), BenchError> {
    let node = ipc::node(domain, "bench-sender", ipc::EventKind::Socket)?;
    let s = iox_services(socket_node(&node)?)?;
    let publisher =
        s.payload.publisher_builder().initial_max_slice_len(buf.len()).create().map_err(iox("payload publisher"))?;
    let notifier = s.payload_event.notifier_builder().create().map_err(iox("payload notifier"))?;
    let acks = s.ack.subscriber_builder().create().map_err(iox("ack subscriber"))?;
    let listener = s.ack_event.listener_builder().create().map_err(iox("ack listener"))?;
    let mut peer = spawn()?;
    // Wait for the peer's subscriber.
    let start = std::time::Instant::now();
    while iceoryx2::service::port_factory::PortFactory::dynamic_config(&s.payload).number_of_subscribers() == 0 {
        if start.elapsed() > TIMEOUT {
            let _ = peer.kill();
            let _ = peer.wait();
            return Err(err("the iceoryx2 bench peer did not subscribe"));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    for i in 0..total {
        let sample = publisher.loan_slice_uninit(buf.len()).map_err(iox("loan"))?;
        let mut sample = if i < warmup {
            sample.write_from_slice(buf)
        } else {
            // Measured messages carry the payload the warm-up wrote into the pool and
            // write only their stamp, as the baseline sender re-sends its filled buffer:
            // both measure moving N bytes, not producing them (a producer that fills
            // 4 MB first evicts the caches the receiver's wake-up then misses; see
            // BENCHMARKS.md).
            // SAFETY: the sample lives in shared memory that the kernel zero-filled and
            // the warm-up wrote: every byte is initialised; the stamp is written below.
            unsafe { sample.assume_init() }
        };
        sample.payload_mut()[..8].copy_from_slice(&monotonic_ns().to_le_bytes());
        sample.send().map_err(iox("send"))?;
        notifier.notify().map_err(iox("notify"))?;
        let latency = loop {
            if let Some(a) = acks.receive().map_err(iox("receive ack"))? {
                break *a;
            }
            if listener.timed_wait(|_| (), TIMEOUT).map_err(iox("wait for ack"))? == 0 {
                let _ = peer.kill();
                let _ = peer.wait();
                return Err(err(format!("iceoryx2 payload {bytes} B: no acknowledgement")));
            }
        };
        if i >= warmup {
            out.push(latency);
        }
    }
    let _ = peer.wait();
    Ok(())
}

/// The payload sweep over the baseline: length-prefixed bincode on a Unix stream.
#[allow(clippy::too_many_arguments)]
fn sweep_baseline(
    bytes: usize,
    warmup: usize,
    total: usize,
    domain: &Domain,
    buf: &mut [u8],
    out: &mut Vec<u64>,
    spawn: impl Fn() -> Result<std::process::Child, BenchError>,
) -> Result<(), BenchError> {
    let path = payload_socket(domain);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| err(e.to_string()))?;
    }
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path).map_err(|e| err(format!("{}: {e}", path.display())))?;
    let mut peer = spawn()?;
    let (mut stream, _) = listener.accept().map_err(|e| err(e.to_string()))?;
    let mut wbuf = Vec::with_capacity(buf.len() + 16);
    for i in 0..total {
        buf[..8].copy_from_slice(&monotonic_ns().to_le_bytes());
        wbuf.clear();
        wbuf.extend_from_slice(&[0; 4]);
        launch::run_folder::codec::encode_into(&*buf, &mut wbuf).map_err(|e| err(e.to_string()))?;
        let len = (wbuf.len() - 4) as u32;
        wbuf[..4].copy_from_slice(&len.to_le_bytes());
        stream.write_all(&wbuf).map_err(|e| err(e.to_string()))?;
        let mut ack = [0u8; 8];
        stream.read_exact(&mut ack).map_err(|e| err(format!("baseline payload {bytes} B: {e}")))?;
        if i >= warmup {
            out.push(u64::from_le_bytes(ack));
        }
    }
    let _ = peer.wait();
    let _ = std::fs::remove_file(&path);
    Ok(())
}

/// `bench peer`: the receiving process of the payload sweep.
pub fn peer(transport: Transport, domain: &Domain, count: usize) -> Result<(), BenchError> {
    pin_to(1);
    match transport {
        Transport::Iceoryx2 => {
            let node = ipc::node(domain, "bench-peer", ipc::EventKind::Socket)?;
            let s = iox_services(socket_node(&node)?)?;
            // Listener first: once the sender sees our subscriber, its notifications are heard.
            let listener =
                ipc::AnyListener::from(s.payload_event.listener_builder().create().map_err(iox("payload listener"))?);
            let acks = s.ack.publisher_builder().create().map_err(iox("ack publisher"))?;
            let notifier = s.ack_event.notifier_builder().create().map_err(iox("ack notifier"))?;
            let subscriber = s.payload.subscriber_builder().create().map_err(iox("payload subscriber"))?;
            ipc::catch_termination();
            let mut done = 0;
            while done < count {
                if ipc::wait_on(&listener, TIMEOUT)? == Wake::Terminate {
                    return Ok(());
                }
                while let Some(sample) = subscriber.receive().map_err(iox("receive"))? {
                    let now = monotonic_ns();
                    let sent = stamp(sample.payload());
                    drop(sample);
                    acks.send_copy(now.saturating_sub(sent)).map_err(iox("send ack"))?;
                    notifier.notify().map_err(iox("notify ack"))?;
                    done += 1;
                }
            }
            Ok(())
        }
        _ => {
            let mut stream = UnixStream::connect(payload_socket(domain)).map_err(|e| err(e.to_string()))?;
            let mut rbuf = Vec::new();
            for _ in 0..count {
                let mut len = [0u8; 4];
                stream.read_exact(&mut len).map_err(|e| err(e.to_string()))?;
                rbuf.resize(u32::from_le_bytes(len) as usize, 0);
                stream.read_exact(&mut rbuf).map_err(|e| err(e.to_string()))?;
                let (payload, _): (Vec<u8>, usize) =
                    launch::run_folder::codec::decode(&rbuf).map_err(|e| err(e.to_string()))?;
                let now = monotonic_ns();
                let sent = stamp(&payload);
                stream.write_all(&now.saturating_sub(sent).to_le_bytes()).map_err(|e| err(e.to_string()))?;
            }
            Ok(())
        }
    }
}
