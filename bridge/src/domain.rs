//! The joining bridge's own domain: claimed at the start (no other run may live there) and swept
//! at the end, as the launcher does with a run's domain.

use crate::BridgeError;
use ipc;
use ipc::Domain;
use std::time::{Duration, Instant};

/// How long leftover processes of the domain get to leave (agents of a killed bridge leave within
/// half a second, when they notice that their bridge is gone).
pub const LEAVE_GRACE: Duration = Duration::from_secs(2);

/// Waits up to [`LEAVE_GRACE`] for the live nodes of `domain` other than this process's that
/// `counts` to leave; returns the ones still there.
fn wait_for(domain: &Domain, counts: impl Fn(&ipc::NodeInfo) -> bool) -> Result<Vec<ipc::NodeInfo>, BridgeError> {
    let me = std::process::id();
    let start = Instant::now();
    loop {
        let alive: Vec<_> =
            ipc::list_nodes(domain)?.into_iter().filter(|n| n.alive && n.pid != me && counts(n)).collect();
        if alive.is_empty() || start.elapsed() > LEAVE_GRACE {
            return Ok(alive);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Refuses a domain where a run or another bridge lives; removes what dead processes left there.
/// Agents may already be waiting for the run's configuration (they may be started first), so
/// nothing of a live process is touched.
pub fn claim(domain: &Domain) -> Result<(), BridgeError> {
    if let Some(n) = wait_for(domain, |n| !n.name.starts_with("agent-"))?.into_iter().next() {
        return Err(BridgeError::DomainBusy { domain: domain.to_string(), node: n.name, pid: n.pid });
    }
    ipc::remove_dead_nodes(domain, ipc::EventKind::Socket)?;
    Ok(())
}

/// After the bridge dropped its iceoryx2 objects: waits for the agents to leave, then removes the
/// domain's files (those of a node still alive stay, with a warning).
pub fn release(domain: &Domain) {
    match wait_for(domain, |_| true) {
        Ok(alive) if alive.is_empty() => {
            let _ = ipc::remove_dead_nodes(domain, ipc::EventKind::Socket);
            let _ = ipc::remove_domain_files(domain);
        }
        Ok(alive) => {
            for n in alive {
                eprintln!(
                    "bridge: node `{}` (pid {}) is still alive in domain `{domain}`; its files stay",
                    n.name, n.pid
                );
            }
        }
        Err(e) => eprintln!("bridge: cannot sweep domain `{domain}`: {e}"),
    }
}
