//! Writing the files of a run folder whole: through a temporary file in the same folder and a
//! rename, so that a reader never sees half a file; and the words for why a file could not be
//! written ("no space left on device"). A temporary file is always a new one
//! ([`create_new_file`]: `O_EXCL | O_NOFOLLOW`), so that a symbolic link or a file planted at its
//! name is never written through, and the rename replaces whatever is at the final name (a link
//! included) without following it.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {}", path.display(), words(source))]
pub struct WriteError {
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

/// An I/O error in words, as a sentence ends: the system's message with a small first letter and
/// without its number ("no space left on device", not "No space left on device (os error 28)"),
/// also when a library wrapped the system's error in its own.
pub fn words(e: &std::io::Error) -> String {
    let text = e.to_string();
    let text = match text.rfind(" (os error ") {
        Some(at) if is_os_number(&text[at + " (os error ".len()..]) => &text[..at],
        _ => &text[..],
    };
    let mut chars = text.chars();
    match chars.next() {
        Some(c) => c.to_lowercase().chain(chars).collect(),
        None => String::new(),
    }
}

/// `28)`: the rest of the standard library's " (os error 28)".
fn is_os_number(tail: &str) -> bool {
    tail.strip_suffix(')').is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
}

/// A bincode encoding error in words: the I/O error inside it when there is one.
pub fn encode_words(e: &bincode::error::EncodeError) -> String {
    match e {
        bincode::error::EncodeError::Io { inner, .. } => words(inner),
        other => other.to_string(),
    }
}

/// The temporary name of `path` while it is written: hidden, in the same folder.
pub fn temporary(path: &Path, extension: Option<&str>) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tail = extension.map_or(String::new(), |e| format!(".{e}"));
    path.with_file_name(format!(".{name}.tmp-{}{tail}", std::process::id()))
}

/// Creates `path` as a new file for writing, never opening what is there: a file or a symbolic
/// link of that name (a temporary file a killed process left, or one planted) is removed first
/// (`unlink` removes a link, not what it points to), then the file is created with `O_EXCL` and
/// `O_NOFOLLOW`, which fail rather than follow a link that appeared meanwhile.
pub fn create_new_file(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    let open = || std::fs::OpenOptions::new().write(true).create_new(true).custom_flags(libc::O_NOFOLLOW).open(path);
    match open() {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            std::fs::remove_file(path)?;
            open()
        }
        other => other,
    }
}

/// Opens `path` for reading without following a symbolic link (`O_NOFOLLOW`): a run folder's
/// files are its own, never somewhere else.
pub fn open_no_follow(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    match std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NOFOLLOW).open(path) {
        Err(e) if e.raw_os_error() == Some(libc::ELOOP) => {
            Err(std::io::Error::other("it is a symbolic link, and a run folder's files are never followed"))
        }
        other => other,
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let mut file = AtomicFile::create(path)?;
    file.write_all(bytes);
    file.commit()
}

/// A file written piece by piece into a temporary file and renamed into place by
/// [`AtomicFile::commit`]; the first error is kept (later writes are dropped) and reported by
/// `commit`, which then removes the temporary file. Dropped uncommitted, it removes it too.
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
    error: Option<std::io::Error>,
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<Self, WriteError> {
        let tmp = temporary(path, None);
        let file = create_new_file(&tmp).map_err(|source| WriteError { path: path.to_path_buf(), source })?;
        Ok(Self { path: path.to_path_buf(), tmp, out: Some(BufWriter::new(file)), error: None })
    }

    /// Appends `bytes`, unless an earlier write failed.
    pub fn write_all(&mut self, bytes: &[u8]) {
        if self.error.is_some() {
            return;
        }
        if let Some(Err(e)) = self.out.as_mut().map(|out| out.write_all(bytes)) {
            self.error = Some(e);
        }
    }

    /// True once a write failed: what follows is dropped.
    pub fn failed(&self) -> bool {
        self.error.is_some()
    }

    /// Flushes and renames the temporary file into place; or reports the first error.
    pub fn commit(mut self) -> Result<(), WriteError> {
        let result = self.finish();
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        result.map_err(|source| WriteError { path: self.path.clone(), source })
    }

    fn finish(&mut self) -> Result<(), std::io::Error> {
        if let Some(e) = self.error.take() {
            self.out = None;
            return Err(e);
        }
        if let Some(mut out) = self.out.take() {
            out.flush()?;
        }
        std::fs::rename(&self.tmp, &self.path)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.is_some() {
            self.out = None;
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn os_errors_read_as_words() {
        let e = std::io::Error::from_raw_os_error(libc::ENOSPC);
        assert_eq!(words(&e), "no space left on device");
        // Wrapped by a library (the PNG encoder does): still words.
        let e = std::io::Error::other(std::io::Error::from_raw_os_error(libc::ENOSPC));
        assert_eq!(words(&e), "no space left on device");
        let e = std::io::Error::other("Custom (os error x) thing");
        assert_eq!(words(&e), "custom (os error x) thing", "only the standard library's number is cut");
    }

    #[test]
    fn a_link_at_a_temporary_or_final_name_is_replaced_not_written_through() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("target");
        std::fs::write(&target, b"precious").unwrap();
        let path = dir.path().join("poses.csv");
        std::os::unix::fs::symlink(&target, &path).unwrap();
        std::os::unix::fs::symlink(&target, temporary(&path, None)).unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"precious");
        assert!(!std::fs::symlink_metadata(&path).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        std::os::unix::fs::symlink(&target, dir.path().join("run.bin")).unwrap();
        let e = open_no_follow(&dir.path().join("run.bin")).unwrap_err();
        assert!(words(&e).contains("symbolic link"), "{e}");
    }

    #[test]
    fn an_atomic_file_appears_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.csv");
        let mut f = AtomicFile::create(&path).unwrap();
        f.write_all(b"x,y\n");
        f.write_all(b"1,2\n");
        assert!(!path.exists(), "not before the commit");
        f.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"x,y\n1,2\n");
        let dropped = AtomicFile::create(&dir.path().join("b.csv")).unwrap();
        drop(dropped);
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["a.csv"], "no temporary file left");
    }
}
