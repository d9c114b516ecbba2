//! Which folder a run writes into, and who may write there. A run (`--out DIR`, or the default
//! `runs/<name>-<date>-<time>`) and a report (`launch report DIR`) each hold the folder's lock
//! ([`FolderLock`], an `flock` on the folder) while they write, so that two never write one
//! folder. `--out` takes a new or empty folder, or the folder of an earlier run, whose files are
//! then removed before the new run starts (a figure the new run does not draw, with
//! `--no-plots`, does not stay behind to be taken for its own); any other folder is refused, and
//! nothing of a run folder is followed through a symbolic link (docs/run-folder.md).

use crate::run_folder::names::{EDGES_CSV, ERRORS_CSV, POSES_CSV, RESOURCES_JSON, RUN_BIN, RUN_MCAP, SUMMARY_JSON};
use std::fs::File;
use std::path::{Path, PathBuf};

/// Every file a run writes into its folder (the figures with their PNGs).
pub const RUN_FILES: [&str; 13] = [
    RUN_BIN,
    SUMMARY_JSON,
    RESOURCES_JSON,
    POSES_CSV,
    ERRORS_CSV,
    EDGES_CSV,
    RUN_MCAP,
    "errors.svg",
    "errors.png",
    "trajectories.svg",
    "trajectories.png",
    "wheels.svg",
    "wheels.png",
];

/// Why a folder cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    #[error("`--out {}`: it exists and is not a folder", path.display())]
    NotAFolder { path: PathBuf },
    #[error(
        "`--out {}`: the folder holds files but no run (`{found}` among them); choose a new or empty folder, or an earlier run's folder (whose files are then replaced)",
        path.display()
    )]
    NotARun { path: PathBuf, found: String },
    #[error("`--out`: {} is a folder, not a file of the earlier run; nothing was removed (move it away, then run again)", path.display())]
    NotAFile { path: PathBuf },
    #[error("{} is being written by another run or report (pid {pid}); wait for it to end", path.display())]
    Busy { path: PathBuf, pid: String },
    #[error("cannot {what} {}: {}", path.display(), crate::run_folder::atomic::words(source))]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl FolderError {
    /// A folder that is not one or holds something else: bad input (exit 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Self::NotAFolder { .. } | Self::NotARun { .. } | Self::NotAFile { .. })
    }
}

/// Held while a run or a report writes a folder: an exclusive `flock` on the folder itself,
/// released by the kernel when the process ends, however it ends.
#[derive(Debug)]
pub struct FolderLock {
    _dir: File,
}

/// How long a busy folder's lock is asked for again before the folder is refused.
const BUSY_RETRY: std::time::Duration = std::time::Duration::from_millis(200);

/// Takes `dir`'s lock, or says who holds it.
pub fn lock(dir: &Path) -> Result<FolderLock, FolderError> {
    use std::os::fd::AsRawFd;
    let io = |what| move |source| FolderError::Io { what, path: dir.to_path_buf(), source };
    let file = File::open(dir).map_err(io("open the folder"))?;
    // A lock just released can stay held for a moment: a child that another thread of the
    // releasing process forked holds a copy of its descriptor until it execs (the descriptor is
    // close-on-exec). So a busy folder is asked again for up to BUSY_RETRY before it is refused.
    let start = std::time::Instant::now();
    loop {
        // SAFETY: flock only reads the descriptor, which `file` keeps open.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
            return Ok(FolderLock { _dir: file });
        }
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
            return Err(io("lock the folder")(e));
        }
        if start.elapsed() >= BUSY_RETRY {
            return Err(FolderError::Busy { path: dir.to_path_buf(), pid: holder(dir) });
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// The pid of the process that holds `dir`'s lock, from `/proc/locks` ("unknown" if not found).
fn holder(dir: &Path) -> String {
    use std::os::unix::fs::MetadataExt;
    let Ok(meta) = std::fs::metadata(dir) else { return "unknown".into() };
    let inode = format!(":{}", meta.ino());
    let locks = std::fs::read_to_string("/proc/locks").unwrap_or_default();
    // `1: FLOCK  ADVISORY  WRITE 1234 08:01:5678 0 EOF`: the pid, then major:minor:inode.
    locks
        .lines()
        .filter(|l| l.contains("FLOCK"))
        .find_map(|l| {
            let words: Vec<&str> = l.split_whitespace().collect();
            let at = words.iter().position(|w| w.ends_with(&inode) && w.matches(':').count() == 2)?;
            Some(words.get(at.checked_sub(1)?)?.to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// The folder a run writes: `out` when given (see the module's rules), else a new folder made
/// from `default` (`runs/<name>-<date>-<time>`, with `-2`, `-3`, … when a run of the same name
/// started in the same second). Returns it with its lock held.
pub fn claim(out: Option<&Path>, default: PathBuf) -> Result<(PathBuf, FolderLock), FolderError> {
    let Some(out) = out else { return claim_new(default) };
    let io = |what| move |source| FolderError::Io { what, path: out.to_path_buf(), source };
    match std::fs::metadata(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(out).map_err(io("create the run folder"))?;
        }
        Err(e) => return Err(io("look at the run folder")(e)),
        Ok(m) if !m.is_dir() => return Err(FolderError::NotAFolder { path: out.to_path_buf() }),
        Ok(_) => {}
    }
    let lock = lock(out)?;
    let mut names = entries(out)?;
    if names.is_empty() {
        return Ok((out.to_path_buf(), lock));
    }
    if !holds_a_run(out) {
        names.sort();
        return Err(FolderError::NotARun { path: out.to_path_buf(), found: names.swap_remove(0) });
    }
    // An earlier run: its files go now, so that none of them is taken for the new run's. Each is
    // looked at first (a folder under a run file's name cannot be removed as a file), and run.bin
    // goes last: a removal that fails leaves a folder that still holds its run, claimable again,
    // never one half emptied.
    let mut doomed: Vec<&String> =
        names.iter().filter(|n| RUN_FILES.contains(&n.as_str()) || is_temporary(n)).collect();
    for name in &doomed {
        let path = out.join(name);
        let m = std::fs::symlink_metadata(&path).map_err(|source| FolderError::Io {
            what: "look at",
            path: path.clone(),
            source,
        })?;
        if m.is_dir() {
            return Err(FolderError::NotAFile { path });
        }
    }
    doomed.sort_by_key(|n| n.as_str() == RUN_BIN);
    for name in doomed {
        let path = out.join(name);
        std::fs::remove_file(&path).map_err(|source| FolderError::Io {
            what: "remove the earlier run's file",
            path,
            source,
        })?;
    }
    Ok((out.to_path_buf(), lock))
}

fn claim_new(default: PathBuf) -> Result<(PathBuf, FolderLock), FolderError> {
    let io = |what, path: &Path| {
        let path = path.to_path_buf();
        move |source| FolderError::Io { what, path, source }
    };
    if let Some(parent) = default.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(io("create the folder of runs", parent))?;
    }
    let name = default.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    for n in 1..=1000 {
        let dir = if n == 1 { default.clone() } else { default.with_file_name(format!("{name}-{n}")) };
        match std::fs::create_dir(&dir) {
            Ok(()) => {
                let lock = lock(&dir)?;
                return Ok((dir, lock));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io("create the run folder", &dir)(e)),
        }
    }
    Err(io("create the run folder", &default)(std::io::Error::from(std::io::ErrorKind::AlreadyExists)))
}

/// The names in `dir`.
fn entries(dir: &Path) -> Result<Vec<String>, FolderError> {
    let io = |source| FolderError::Io { what: "read the run folder", path: dir.to_path_buf(), source };
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io)? {
        names.push(e.map_err(io)?.file_name().to_string_lossy().into_owned());
    }
    Ok(names)
}

/// Whether `dir` holds a run: a `run.bin` that is a file of its own (not a link) and starts
/// as a recording does.
pub fn holds_a_run(dir: &Path) -> bool {
    use std::io::Read;
    let bin = dir.join(RUN_BIN);
    let mut magic = Vec::new();
    if crate::run_folder::codec::write_serde(&crate::run_folder::recording::MAGIC, &mut magic).is_err() {
        return false;
    }
    let mut start = vec![0u8; magic.len()];
    let regular = std::fs::symlink_metadata(&bin).is_ok_and(|m| m.file_type().is_file());
    regular
        && crate::run_folder::atomic::open_no_follow(&bin)
            .and_then(|mut f| f.read_exact(&mut start))
            .is_ok_and(|()| start == magic)
}

/// Whether `name` is the temporary name of a run file (`.poses.csv.tmp-1234`,
/// `.errors.png.tmp-1234.png`), as [`crate::run_folder::atomic::temporary`] makes them.
pub fn is_temporary(name: &str) -> bool {
    let Some((base, tail)) = name.strip_prefix('.').and_then(|n| n.split_once(".tmp-")) else { return false };
    let pid = tail.split_once('.').map_or(tail, |(pid, _)| pid);
    RUN_FILES.contains(&base) && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
}

/// Removes the temporary files that an earlier run or report of `dir`, killed while it wrote,
/// left behind; call it with the folder's lock held (then no other process writes them).
/// Returns their names.
pub fn remove_stale_temporaries(dir: &Path) -> Result<Vec<String>, FolderError> {
    let mut removed = Vec::new();
    for name in entries(dir)?.into_iter().filter(|n| is_temporary(n)) {
        let path = dir.join(&name);
        match std::fs::remove_file(&path) {
            Ok(()) => removed.push(name),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => return Err(FolderError::Io { what: "remove the stale temporary file", path, source }),
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_recognised() {
        assert!(is_temporary(".poses.csv.tmp-1234"));
        assert!(is_temporary(".errors.png.tmp-99.png"));
        assert!(!is_temporary(".notes.txt.tmp-1"));
        assert!(!is_temporary(".poses.csv.tmp-"));
        assert!(!is_temporary("poses.csv"));
        assert!(!is_temporary(".poses.csv.tmp-12x"));
    }

    #[test]
    fn a_folder_is_new_empty_or_an_earlier_run_and_one_writer_at_a_time() {
        let root = tempfile::tempdir().unwrap();
        let new = root.path().join("a/b");
        let (dir, held) = claim(Some(&new), PathBuf::new()).unwrap();
        assert_eq!(dir, new);
        assert!(matches!(lock(&new), Err(FolderError::Busy { .. })), "held by the claim");
        drop(held);
        // Not a run: refused, naming a file, and left as it was.
        std::fs::write(new.join("notes.txt"), b"mine").unwrap();
        let e = claim(Some(&new), PathBuf::new()).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("`notes.txt`"), "{e}");
        // A file: refused.
        let file = root.path().join("f");
        std::fs::write(&file, b"x").unwrap();
        assert!(matches!(claim(Some(&file), PathBuf::new()), Err(FolderError::NotAFolder { .. })));
        // An earlier run: its files (and temporaries) go, anything else stays.
        let mut magic = Vec::new();
        crate::run_folder::codec::write_serde(&crate::run_folder::recording::MAGIC, &mut magic).unwrap();
        std::fs::write(new.join(RUN_BIN), &magic).unwrap();
        std::fs::write(new.join("errors.svg"), b"old").unwrap();
        std::fs::write(new.join(".poses.csv.tmp-7"), b"old").unwrap();
        claim(Some(&new), PathBuf::new()).unwrap();
        let mut left = entries(&new).unwrap();
        left.sort();
        assert_eq!(left, ["notes.txt"]);
        // A linked run.bin is no run.
        std::fs::remove_file(new.join("notes.txt")).unwrap();
        std::fs::write(root.path().join("real.bin"), &magic).unwrap();
        std::os::unix::fs::symlink(root.path().join("real.bin"), new.join(RUN_BIN)).unwrap();
        assert!(matches!(claim(Some(&new), PathBuf::new()), Err(FolderError::NotARun { .. })));
        // Default folders never collide.
        let d = root.path().join("runs/x-1");
        let (a, _la) = claim(None, d.clone()).unwrap();
        let (b, _lb) = claim(None, d.clone()).unwrap();
        assert_eq!((a, b), (d.clone(), root.path().join("runs/x-1-2")));
    }

    #[test]
    fn an_earlier_run_that_cannot_be_emptied_is_refused_before_anything_is_removed() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("run");
        std::fs::create_dir(&dir).unwrap();
        let mut magic = Vec::new();
        crate::run_folder::codec::write_serde(&crate::run_folder::recording::MAGIC, &mut magic).unwrap();
        std::fs::write(dir.join(RUN_BIN), &magic).unwrap();
        std::fs::write(dir.join(POSES_CSV), b"old").unwrap();
        std::fs::create_dir(dir.join(SUMMARY_JSON)).unwrap();
        let e = claim(Some(&dir), PathBuf::new()).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("summary.json is a folder"), "{e}");
        // Nothing went: the earlier run is whole, and still a run.
        assert!(dir.join(RUN_BIN).is_file() && dir.join(POSES_CSV).is_file() && holds_a_run(&dir));
    }
}
