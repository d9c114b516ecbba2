//! The nodes of a domain as iceoryx2's registry lists them, the removal of what dead ones left
//! behind, and the files of a domain.

use crate::domain::Domain;
use crate::error::{IpcError, iox};
use crate::futex_service::FutexIpc;
use crate::service::{Ipc, config};
use iceoryx2::prelude::*;
use messages::launch_to_all::EventKind;

/// A node of a domain, as iceoryx2's node registry lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// The node's name (`launch`, `plant`, `agent-2`, …); empty if its details are unreadable.
    pub name: String,
    pub pid: u32,
    /// False: the process is gone and left its resources behind.
    pub alive: bool,
}

/// The nodes registered in `domain`, alive and dead.
pub fn list_nodes(domain: &Domain) -> Result<Vec<NodeInfo>, IpcError> {
    use iceoryx2::node::NodeView;
    let cfg = config(domain)?;
    let mut out = Vec::new();
    Node::<Ipc>::list(&cfg, |state| {
        let (view_details, alive) = match &state {
            NodeState::Alive(v) => (v.details().clone(), true),
            NodeState::Dead(v) => (v.details().clone(), false),
            _ => return CallbackProgression::Continue,
        };
        let (name, pid) = match view_details {
            Some(d) => (d.name().to_string(), d.process_id().value() as u32),
            None => (String::new(), 0),
        };
        out.push(NodeInfo { name, pid, alive });
        CallbackProgression::Continue
    })
    .map_err(iox(format!("list the nodes of domain `{domain}`")))?;
    Ok(out)
}

/// Removes what dead nodes of `domain` left behind (their ports, connections, and the services
/// only they held), as nodes of event kind `kind` (the storage of a listener is named after its
/// kind: removed as the other kind, it would stay until [`remove_domain_files`]). Returns how many
/// dead nodes were cleaned up.
pub fn remove_dead_nodes(domain: &Domain, kind: EventKind) -> Result<usize, IpcError> {
    match kind {
        EventKind::Socket => remove_dead_nodes_of::<Ipc>(domain),
        EventKind::Futex => remove_dead_nodes_of::<FutexIpc>(domain),
    }
}

fn remove_dead_nodes_of<S: iceoryx2::service::Service>(domain: &Domain) -> Result<usize, IpcError> {
    let cfg = config(domain)?;
    let mut dead = Vec::new();
    Node::<S>::list(&cfg, |state| {
        if let NodeState::Dead(v) = state {
            dead.push(v);
        }
        CallbackProgression::Continue
    })
    .map_err(iox(format!("list the nodes of domain `{domain}`")))?;
    let mut cleaned = 0;
    for v in dead {
        if v.try_remove_stale_resources().is_ok() {
            cleaned += 1;
        }
    }
    Ok(cleaned)
}

/// Called by a plant, an agent or a bridge that found no run in `domain`, once its own iceoryx2
/// objects are gone: when no process of the domain is alive, it removes what is left of it,
/// iceoryx2's `…global_mgmt` and its lock file among it, as the launcher does at the end of a run.
/// With any node alive it leaves everything alone. (A launcher refuses a domain in which any node
/// is alive, so no run starts there while such a process waits; only one that starts in the very
/// moment it leaves could lose its first files.) Returns whether it removed anything.
pub fn release_domain_if_unused(domain: &Domain) -> bool {
    let Ok(nodes) = list_nodes(domain) else { return false };
    if nodes.iter().any(|n| n.alive) {
        return false;
    }
    // The kind of the dead nodes is unknown here; whatever the wrong kind leaves, the files go.
    let _ = remove_dead_nodes(domain, EventKind::Socket);
    remove_domain_files(domain).is_ok_and(|removed| !removed.is_empty())
}

/// What a plant or an agent that found no run in `domain` does once its own iceoryx2 objects are
/// gone: releases the domain ([`release_domain_if_unused`]) and says whether it was told to stop
/// meanwhile (its launcher gave up at the start). Then the missing run is not its error, and it
/// leaves without the "no run is live" line, which would mislead.
pub fn leave_without_a_run(domain: &Domain) -> bool {
    release_domain_if_unused(domain);
    crate::termination_requested()
}

/// The folders where iceoryx2 keeps the files of a domain: shared memory and its root folder.
pub fn resource_dirs(domain: &Domain) -> Result<Vec<std::path::PathBuf>, IpcError> {
    let cfg = config(domain)?;
    let root = std::path::PathBuf::from(cfg.global.root_path().to_string());
    Ok(vec!["/dev/shm".into(), root.clone(), root.join("services"), root.join("nodes")])
}

/// Deletes every file of `domain` that iceoryx2 left in /dev/shm and in its root folder (node
/// folders that end up empty go too). Call it only once every process of the domain has ended:
/// iceoryx2 keeps a small `…global_mgmt` file per prefix even after a clean exit.
/// Returns the paths removed.
pub fn remove_domain_files(domain: &Domain) -> Result<Vec<std::path::PathBuf>, IpcError> {
    let pre = domain.prefix();
    let mut removed = Vec::new();
    let dirs = resource_dirs(domain)?;
    let visit = |dir: &std::path::Path, removed: &mut Vec<std::path::PathBuf>| {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let is_file = e.file_type().map(|t| t.is_file()).unwrap_or(false);
            if is_file && e.file_name().to_string_lossy().starts_with(&pre) && std::fs::remove_file(&path).is_ok() {
                removed.push(path);
            }
        }
    };
    for d in &dirs {
        visit(d, &mut removed);
    }
    // Node folders (named by node id) hold prefixed files of their node.
    if let Some(nodes) = dirs.last()
        && let Ok(entries) = std::fs::read_dir(nodes)
    {
        for e in entries.flatten() {
            if e.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                let before = removed.len();
                visit(&e.path(), &mut removed);
                if removed.len() > before {
                    let _ = std::fs::remove_dir(e.path()); // only succeeds when empty
                }
            }
        }
    }
    Ok(removed)
}
