//! Fast DDS's shared-memory files in `/dev/shm`: which a process of ours owns, and their removal
//! once no live process holds them, so that an rclpy node we started and ended (or killed) leaves
//! none behind.
//!
//! rclpy's middleware (Fast DDS) turns its shared-memory transport on with
//! `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`. Each participant makes a segment `fastdds_<16 hex>`
//! and holds an `flock` on its lock file `fastdds_<16 hex>_el` while it lives. Each port it
//! listens on has `fastdds_port<P>`, the listener's lock file `fastdds_port<P>_el`, and the
//! semaphore `sem.fastdds_port<P>_mutex`. A participant that ends cleanly (rclpy's shutdown on
//! SIGINT) removes its segment, but a killed one leaves it, and port files stay after their last
//! listener. The ports of ROS domain id `d` are `7400 + 250 d` to `7400 + 250 d + 249` (the RTPS
//! port mapping), so a domain id that only we use (a lock file per id) has port files that only
//! we made.
//!
//! Nothing is removed that a live process holds: a file is removed only after an `flock` on its
//! lock file was taken (and released), which fails while its owner lives.
//!
//! ```
//! use bench::fastdds_shm;
//!
//! // Domain 5's ports, as the RTPS mapping gives them.
//! assert_eq!(fastdds_shm::domain_ports(5), 8650..=8899);
//! // A process with no Fast DDS participant owns no segment.
//! assert!(fastdds_shm::segments_of(std::process::id()).is_empty());
//! ```

use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

/// Where Fast DDS puts its files.
pub const SHM_DIR: &str = "/dev/shm";

/// At most this many entries of `/dev/shm` or `/proc/PID/fd` are looked at.
const MAX_ENTRIES: usize = 100_000;

/// The ports of ROS domain id `id` (`7400 + 250 id`, 250 of them).
pub fn domain_ports(id: u16) -> RangeInclusive<u32> {
    let base = 7400 + 250 * u32::from(id);
    base..=base + 249
}

/// The participant segments (`fastdds_<16 hex>`) whose lock files process `pid` holds open, read
/// from `/proc/PID/fd` while it runs; empty for a process that is gone or has none.
pub fn segments_of(pid: u32) -> Vec<String> {
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else { return Vec::new() };
    let mut out = Vec::new();
    for fd in fds.take(MAX_ENTRIES).flatten() {
        let Ok(target) = std::fs::read_link(fd.path()) else { continue };
        if target.parent() != Some(Path::new(SHM_DIR)) {
            continue;
        }
        let name = target.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        if let Some(seg) = name.strip_suffix("_el").filter(|s| is_segment(s))
            && !out.iter().any(|o| o == seg)
        {
            out.push(seg.to_string());
        }
    }
    out
}

/// `fastdds_` and 16 hex digits: a participant's segment (not a port's).
fn is_segment(name: &str) -> bool {
    name.strip_prefix("fastdds_").is_some_and(|h| h.len() == 16 && h.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// The port of `fastdds_port<P>`, `fastdds_port<P>_el` or `sem.fastdds_port<P>_mutex`.
fn port_of(name: &str) -> Option<u32> {
    let rest = name.strip_prefix("sem.").unwrap_or(name).strip_prefix("fastdds_port")?;
    let digits = rest.strip_suffix("_el").or_else(|| rest.strip_suffix("_mutex")).unwrap_or(rest);
    if digits.is_empty() || digits.len() > 5 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The port files in `dir` (`SHM_DIR` but in tests) of ROS domain `id`'s ports.
pub fn port_files(dir: &Path, id: u16) -> Vec<String> {
    let range = domain_ports(id);
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    entries
        .take(MAX_ENTRIES)
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|n| port_of(n).is_some_and(|p| range.contains(&p)))
        .collect()
}

/// Whether a live process holds `lock` (an `flock` on it fails). A lock file that is not there
/// is held by no one.
fn held(lock: &Path) -> bool {
    use std::os::fd::AsRawFd;
    let Ok(f) = std::fs::File::open(lock) else { return false };
    // SAFETY: flock on a file descriptor we own; the lock goes with it when `f` is closed.
    let r = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    r != 0
}

/// What [`remove_unheld`] did.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Removal {
    /// The files removed.
    pub removed: Vec<String>,
    /// Segments and ports left because a live process holds them.
    pub held: Vec<String>,
}

/// Removes, from `dir` (`SHM_DIR` but in tests), each of `segments` and every port file of domain
/// `domain_id`'s ports, unless a live process holds it.
pub fn remove_unheld(dir: &Path, segments: &[String], domain_id: Option<u16>) -> Removal {
    fn remove(r: &mut Removal, path: PathBuf) {
        if std::fs::remove_file(&path).is_ok() {
            r.removed.push(path.file_name().unwrap_or_default().to_string_lossy().into_owned());
        }
    }
    let mut r = Removal::default();
    for seg in segments.iter().filter(|s| is_segment(s)) {
        if held(&dir.join(format!("{seg}_el"))) {
            r.held.push(seg.clone());
        } else {
            remove(&mut r, dir.join(seg));
            remove(&mut r, dir.join(format!("{seg}_el")));
        }
    }
    let Some(id) = domain_id else { return r };
    let mut ports: Vec<u32> = port_files(dir, id).iter().filter_map(|n| port_of(n)).collect();
    ports.sort_unstable();
    ports.dedup();
    for p in ports {
        if held(&dir.join(format!("fastdds_port{p}_el"))) {
            r.held.push(format!("fastdds_port{p}"));
            continue;
        }
        for name in [format!("fastdds_port{p}"), format!("fastdds_port{p}_el"), format!("sem.fastdds_port{p}_mutex")] {
            remove(&mut r, dir.join(name));
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::AsRawFd;

    fn touch(dir: &Path, name: &str) -> std::fs::File {
        std::fs::File::create(dir.join(name)).unwrap()
    }

    #[test]
    fn names_are_told_apart() {
        assert!(is_segment("fastdds_04f8430e9b719ab6"));
        assert!(!is_segment("fastdds_port52161") && !is_segment("fastdds_04f8430e9b719ab6_el"));
        assert_eq!(port_of("fastdds_port52161"), Some(52161));
        assert_eq!(port_of("fastdds_port52161_el"), Some(52161));
        assert_eq!(port_of("sem.fastdds_port7000_mutex"), Some(7000));
        for other in ["fastdds_port", "fastdds_port1234567", "fastdds_portx_el", "sem.other", "iox2_x"] {
            assert_eq!(port_of(other), None, "{other}");
        }
        assert_eq!(domain_ports(0), 7400..=7649);
        assert_eq!(domain_ports(232), 65400..=65649);
    }

    #[test]
    fn only_what_no_live_holder_locks_is_removed_and_only_of_the_domain() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        // A dead participant's segment, a live one's (its lock held here), a port of domain 1 with
        // no listener, one with a listener, and a port of domain 2.
        for n in ["fastdds_00000000000000aa", "fastdds_00000000000000aa_el", "fastdds_00000000000000bb"] {
            touch(d, n);
        }
        let live = touch(d, "fastdds_00000000000000bb_el");
        // SAFETY: flock on a file descriptor we own.
        assert_eq!(unsafe { libc::flock(live.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) }, 0);
        for n in ["fastdds_port7661", "fastdds_port7661_el", "sem.fastdds_port7661_mutex", "fastdds_port7663"] {
            touch(d, n);
        }
        let listener = touch(d, "fastdds_port7663_el");
        // SAFETY: as above.
        assert_eq!(unsafe { libc::flock(listener.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) }, 0);
        touch(d, "fastdds_port7911");
        let mut files = port_files(d, 1);
        files.sort();
        assert_eq!(files.len(), 5, "{files:?}");
        let segs = ["fastdds_00000000000000aa".to_string(), "fastdds_00000000000000bb".to_string()];
        let mut r = remove_unheld(d, &segs, Some(1));
        r.removed.sort();
        assert_eq!(
            r.removed,
            [
                "fastdds_00000000000000aa",
                "fastdds_00000000000000aa_el",
                "fastdds_port7661",
                "fastdds_port7661_el",
                "sem.fastdds_port7661_mutex"
            ]
        );
        assert_eq!(r.held, ["fastdds_00000000000000bb", "fastdds_port7663"]);
        for left in ["fastdds_00000000000000bb", "fastdds_port7663", "fastdds_port7911"] {
            assert!(d.join(left).exists(), "{left}");
        }
        // Once their holders are gone, they go too.
        drop((live, listener));
        assert_eq!(remove_unheld(d, &segs, Some(1)).removed.len(), 4);
    }

    #[test]
    fn a_process_owns_the_segments_whose_lock_files_it_holds_open_in_dev_shm() {
        // A lock file of a made-up participant in the real `/dev/shm`, held open by this process,
        // and the same name in another folder, which does not count.
        let seg = format!("fastdds_{:016x}", 0xf0f0_0000_0000_0000u64 | u64::from(std::process::id()));
        let tmp = tempfile::tempdir().unwrap();
        let _elsewhere = touch(tmp.path(), &format!("{seg}_el"));
        assert!(!segments_of(std::process::id()).contains(&seg));
        let shm = Path::new(SHM_DIR);
        let el = touch(shm, &format!("{seg}_el"));
        let _seg = touch(shm, &seg);
        let owned = segments_of(std::process::id());
        drop(el);
        let r = remove_unheld(shm, std::slice::from_ref(&seg), None);
        assert!(owned.contains(&seg), "{owned:?}");
        assert_eq!(r.removed, [seg.clone(), format!("{seg}_el")]);
        assert!(segments_of(u32::MAX).is_empty());
    }
}
