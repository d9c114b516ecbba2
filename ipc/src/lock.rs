//! Locks of roles that must be unique in a domain (one agent per robot): an exclusive `flock`
//! that the kernel releases when the process ends, however it ends.

use crate::{Domain, IpcError, config, sys};
use messages::RobotId;

/// Held by the one agent process that drives robot `id` of a domain: an exclusive `flock` on
/// `<iceoryx2 root>/<prefix>agent-<id>.lock`, released by the kernel when the process ends, however
/// it ends. The file holds the owner's pid and host, for the message that refuses a second agent
/// (a bridge holds the lock of a robot whose agent runs on another host, naming that one).
#[derive(Debug)]
pub struct AgentLock {
    _file: std::fs::File,
}

/// Who holds an agent lock: the process and the host it runs on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LockHolder {
    pub pid: u32,
    /// Empty when the lock file names no host.
    pub host: String,
}

impl std::fmt::Display for LockHolder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {}", self.pid)?;
        if !self.host.is_empty() {
            write!(f, " on host {}", self.host)?;
        }
        Ok(())
    }
}

/// Takes robot `id`'s lock in `domain` for this process on this host; `Ok(Err(holder))` when
/// someone holds it already.
pub fn lock_agent(domain: &Domain, id: RobotId) -> Result<Result<AgentLock, LockHolder>, IpcError> {
    lock_agent_for(domain, id, &LockHolder { pid: std::process::id(), host: sys::host_name() })
}

/// [`lock_agent`] naming `holder` in the lock file (a bridge, for an agent on another host).
pub fn lock_agent_for(
    domain: &Domain,
    id: RobotId,
    holder: &LockHolder,
) -> Result<Result<AgentLock, LockHolder>, IpcError> {
    use std::io::{Read, Seek, Write};
    use std::os::fd::AsRawFd;
    let root = std::path::PathBuf::from(config(domain)?.global.root_path().to_string());
    let path = root.join(format!("{}agent-{id}.lock", domain.prefix()));
    let shown = path.display().to_string();
    let io = |what: &'static str| {
        let path = shown.clone();
        move |source: std::io::Error| IpcError::File { what, path, source }
    };
    std::fs::create_dir_all(&root).map_err(io("create the folder of"))?;
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io("open the agent lock file"))?;
    if !sys::try_lock_exclusive(file.as_raw_fd()) {
        let mut text = String::new();
        let _ = file.read_to_string(&mut text);
        let mut words = text.split_whitespace();
        let pid = words.next().and_then(|w| w.parse().ok()).unwrap_or(0);
        return Ok(Err(LockHolder { pid, host: words.next().unwrap_or("").to_string() }));
    }
    file.set_len(0).map_err(io("write the agent lock file"))?;
    file.rewind().map_err(io("write the agent lock file"))?;
    write!(file, "{} {}", holder.pid, holder.host).map_err(io("write the agent lock file"))?;
    Ok(Ok(AgentLock { _file: file }))
}
