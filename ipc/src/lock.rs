//! Locks of roles that must be unique in a domain (one agent per robot, one plant, one serving
//! bridge): an exclusive `flock` that the kernel releases when the process ends, however it ends.

use crate::domain::Domain;
use crate::error::IpcError;
use crate::service::config;
use crate::sys;
use messages::RobotId;

/// A role that at most one process of a domain may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UniqueRole {
    /// The controller of one robot.
    Agent(RobotId),
    /// The simulator: two plants would both answer the launcher's ticks, mixing their frames.
    Plant,
    /// The bridge of a domain: on the run's host the one that serves the run to other hosts, on
    /// an agents' host the one that joins it.
    Bridge,
    /// The ROS 2 bridge that publishes a run to ROS 2 (`ros2-bridge`): two would publish every
    /// topic twice.
    Ros2Bridge,
}

impl UniqueRole {
    /// The lock file's name after the domain's prefix.
    fn file_name(self) -> String {
        match self {
            Self::Agent(id) => format!("agent-{id}.lock"),
            Self::Plant => "plant.lock".into(),
            Self::Bridge => "bridge.lock".into(),
            Self::Ros2Bridge => "ros2-bridge.lock".into(),
        }
    }
}

impl std::fmt::Display for UniqueRole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Agent(id) => write!(f, "agent {id}"),
            Self::Plant => f.write_str("plant"),
            Self::Bridge => f.write_str("bridge"),
            Self::Ros2Bridge => f.write_str("ROS 2 bridge"),
        }
    }
}

/// Held by the one process of a domain in a [`UniqueRole`]: an exclusive `flock` on
/// `<iceoryx2 root>/<prefix><role>.lock` (mode 0600), released by the kernel when the process
/// ends, however it ends. The file holds the owner's pid and host, for the message that refuses a
/// second one (a bridge holds the lock of a robot whose agent runs on another host, naming that
/// one).
#[derive(Debug)]
pub struct RoleLock {
    _file: std::fs::File,
}

/// The lock of an agent (kept under its first name).
pub type AgentLock = RoleLock;

/// Who holds a role lock: the process and the host it runs on.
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

/// Takes `role`'s lock in `domain` for this process on this host; `Ok(Err(holder))` when someone
/// holds it already.
pub fn lock_role(domain: &Domain, role: UniqueRole) -> Result<Result<RoleLock, LockHolder>, IpcError> {
    lock_role_for(domain, role, &LockHolder { pid: std::process::id(), host: sys::host_name() })
}

/// Takes robot `id`'s lock in `domain` for this process on this host; `Ok(Err(holder))` when
/// someone holds it already.
pub fn lock_agent(domain: &Domain, id: RobotId) -> Result<Result<AgentLock, LockHolder>, IpcError> {
    lock_role(domain, UniqueRole::Agent(id))
}

/// [`lock_agent`] naming `holder` in the lock file (a bridge, for an agent on another host).
pub fn lock_agent_for(
    domain: &Domain,
    id: RobotId,
    holder: &LockHolder,
) -> Result<Result<AgentLock, LockHolder>, IpcError> {
    lock_role_for(domain, UniqueRole::Agent(id), holder)
}

/// [`lock_role`] naming `holder` in the lock file.
pub fn lock_role_for(
    domain: &Domain,
    role: UniqueRole,
    holder: &LockHolder,
) -> Result<Result<RoleLock, LockHolder>, IpcError> {
    use std::io::{Read, Seek, Write};
    use std::os::fd::AsRawFd;
    use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
    let root = std::path::PathBuf::from(config(domain)?.global.root_path().to_string());
    let path = root.join(format!("{}{}", domain.prefix(), role.file_name()));
    let shown = path.display().to_string();
    let io = |what: &'static str| {
        let path = shown.clone();
        move |source: std::io::Error| IpcError::File { what, path, source }
    };
    std::fs::create_dir_all(&root).map_err(io("create the folder of"))?;
    // Owner only, like iceoryx2's own files; never through a link planted at the name.
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW)
        .open(&path)
        .map_err(io("open the lock file"))?;
    if !sys::try_lock_exclusive(file.as_raw_fd()) {
        let mut text = String::new();
        let _ = Read::by_ref(&mut file).take(256).read_to_string(&mut text);
        let mut words = text.split_whitespace();
        let pid = words.next().and_then(|w| w.parse().ok()).unwrap_or(0);
        return Ok(Err(LockHolder { pid, host: words.next().unwrap_or("").to_string() }));
    }
    // A file an earlier version left with a wider mode is narrowed (we hold it, so it is ours).
    file.set_permissions(std::fs::Permissions::from_mode(0o600)).map_err(io("restrict the lock file"))?;
    file.set_len(0).map_err(io("write the lock file"))?;
    file.rewind().map_err(io("write the lock file"))?;
    write!(file, "{} {}", holder.pid, holder.host).map_err(io("write the lock file"))?;
    Ok(Ok(RoleLock { _file: file }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_role_is_held_once_per_domain_and_its_file_is_the_owners_only() {
        use std::os::unix::fs::PermissionsExt;
        let domain = Domain::new(&format!("locktest{}", std::process::id())).unwrap();
        let plant = lock_role(&domain, UniqueRole::Plant).unwrap().unwrap();
        let again = lock_role(&domain, UniqueRole::Plant).unwrap();
        assert_eq!(again.unwrap_err(), LockHolder { pid: std::process::id(), host: sys::host_name() });
        // Another role, or the same role in another domain, is free.
        let bridge = lock_role(&domain, UniqueRole::Bridge).unwrap().unwrap();
        let root = std::path::PathBuf::from(config(&domain).unwrap().global.root_path().to_string());
        let file = root.join(format!("{}plant.lock", domain.prefix()));
        assert_eq!(std::fs::metadata(&file).unwrap().permissions().mode() & 0o777, 0o600);
        drop((plant, bridge));
        assert!(lock_role(&domain, UniqueRole::Plant).unwrap().is_ok(), "released with its holder");
        for r in ["plant.lock", "bridge.lock"] {
            let _ = std::fs::remove_file(root.join(format!("{}{r}", domain.prefix())));
        }
    }
}
