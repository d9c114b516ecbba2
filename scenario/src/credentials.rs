//! The bridge's secrets as files, read bounded and checked (no cryptography here): a host's key
//! file, one line `USER:PASSWORD`, and the run's host's users file, one line
//! `USER:PASSWORD:ROBOTS` per joining host. Both are the owner's only (mode 600). The launcher
//! checks them with these functions before it starts anything; the bridge reads them again.

use messages::MAX_ROBOTS;
use std::path::{Path, PathBuf};

/// The shortest password a key or users file may hold, in characters.
pub const MIN_PASSWORD: usize = 16;
/// The largest key or users file read.
pub const MAX_FILE_BYTES: u64 = 64 * 1024;
/// The longest user name.
pub const MAX_USER: usize = 64;

/// Why a key or users file was refused: the file, and what is wrong (with its line, where one is).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{flag} {path}`: {why}")]
pub struct CredentialsError {
    /// The flag that named the file (`--key-file`, `--users`).
    pub flag: &'static str,
    pub path: String,
    pub why: String,
}

/// One host's user and password (a key file's line).
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    pub user: String,
    pub password: String,
}

impl std::fmt::Debug for Credentials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Credentials({}, <password>)", self.user)
    }
}

/// A host of the users file: its credentials and the robots it may drive.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct User {
    pub credentials: Credentials,
    /// Robot ids, 1 to [`MAX_ROBOTS`], each in one user's line only.
    pub robots: Vec<u32>,
}

/// The run's host's users file: who may join, and which robots each may drive.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Users {
    pub path: PathBuf,
    pub users: Vec<User>,
}

impl Users {
    /// The user who may drive robot `id`.
    pub fn driver_of(&self, id: u32) -> Option<&User> {
        self.users.iter().find(|u| u.robots.contains(&id))
    }

    /// The user called `name`.
    pub fn get(&self, name: &str) -> Option<&User> {
        self.users.iter().find(|u| u.credentials.user == name)
    }

    /// Checks the file against the robots the run serves to other hosts (`served`, given with
    /// `flag`): each of them has a user, and no user may drive a robot that runs on the run's host.
    pub fn check_serves(&self, flag: &'static str, served: &[u32]) -> Result<(), CredentialsError> {
        let bad = |why: String| CredentialsError { flag: "--users", path: self.path.display().to_string(), why };
        let list = served.iter().map(u32::to_string).collect::<Vec<_>>().join(",");
        if let Some(id) = served.iter().find(|id| self.driver_of(**id).is_none()) {
            return Err(bad(format!(
                "no user may drive robot {id}, which the run serves to other hosts ({flag} {list})"
            )));
        }
        for u in &self.users {
            if let Some(id) = u.robots.iter().find(|id| !served.contains(id)) {
                return Err(bad(format!(
                    "user `{}` may drive robot {id}, which is not served to other hosts ({flag} {list})",
                    u.credentials.user
                )));
            }
        }
        Ok(())
    }
}

/// Which file says who may join a run from other hosts: the flag the run's host was given.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AccessFile {
    /// `--key-file FILE`: one key, `USER:PASSWORD`, that every host holds; each holder is trusted
    /// fully.
    Key(PathBuf),
    /// `--users FILE`: one line `USER:PASSWORD:ROBOTS` per host; each host holds its own
    /// `USER:PASSWORD` and may drive its robots only.
    Users(PathBuf),
}

impl AccessFile {
    /// The flag that names the file.
    pub fn flag(&self) -> &'static str {
        match self {
            Self::Key(_) => "--key-file",
            Self::Users(_) => "--users",
        }
    }

    pub fn path(&self) -> &Path {
        match self {
            Self::Key(p) | Self::Users(p) => p,
        }
    }
}

/// Reads a secret's file: a regular file of the owner's only, at most [`MAX_FILE_BYTES`], UTF-8.
pub(crate) fn read_private(flag: &'static str, path: &Path) -> Result<String, CredentialsError> {
    use std::io::Read;
    use std::os::unix::fs::PermissionsExt;
    let bad = |why: String| CredentialsError { flag, path: path.display().to_string(), why };
    let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
    if !meta.is_file() {
        return Err(bad("not a regular file".into()));
    }
    let mode = meta.permissions().mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(bad(format!("its mode is {mode:03o}; it holds a secret, so allow its owner only (chmod 600)")));
    }
    let mut text = String::new();
    let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
    file.take(MAX_FILE_BYTES + 1).read_to_string(&mut text).map_err(|e| bad(e.to_string()))?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(bad(format!("it is longer than {MAX_FILE_BYTES} bytes")));
    }
    Ok(text)
}

/// The lines that say something, with their numbers from 1; with `comments`, a line that starts
/// with `#` says nothing. (A key file has no comments: Zenoh reads it as its dictionary.)
fn lines(text: &str, comments: bool) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .map(str::trim)
        .enumerate()
        .filter(move |(_, l)| !(l.is_empty() || comments && l.starts_with('#')))
        .map(|(i, l)| (i + 1, l))
}

fn check_user(user: &str) -> Result<(), String> {
    if user.is_empty()
        || user.len() > MAX_USER
        || !user.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    {
        return Err(format!("USER `{}` must be 1 to {MAX_USER} of A-Z a-z 0-9 _ -", crate::name::printable(user)));
    }
    Ok(())
}

fn check_password(password: &str) -> Result<(), String> {
    // Characters, not bytes: 16 bytes of a UTF-8 password may be only 5 characters.
    if password.chars().count() < MIN_PASSWORD || password.chars().any(|c| c.is_whitespace() || c == ':') {
        return Err(format!("PASSWORD must be at least {MIN_PASSWORD} characters without spaces or colons"));
    }
    Ok(())
}

/// Reads and checks a key file (`--key-file`): one line `USER:PASSWORD`.
pub fn read_key_file(path: &Path) -> Result<Credentials, CredentialsError> {
    let flag = "--key-file";
    let bad = |why: String| CredentialsError { flag, path: path.display().to_string(), why };
    let text = read_private(flag, path)?;
    let found: Vec<(usize, &str)> = lines(&text, false).collect();
    let [(_, line)] = found.as_slice() else {
        return Err(bad(format!("it must hold one line USER:PASSWORD, it holds {}", found.len())));
    };
    let (user, password) = line.split_once(':').ok_or_else(|| bad("the line is not USER:PASSWORD".into()))?;
    let (user, password) = (user.trim(), password.trim());
    check_user(user).map_err(bad)?;
    check_password(password).map_err(bad)?;
    Ok(Credentials { user: user.into(), password: password.into() })
}

/// Reads and checks a users file (`--users`): one line `USER:PASSWORD:ROBOTS` per host that may
/// join, ROBOTS a comma-separated list of robot ids; every user and every robot once.
pub fn read_users_file(path: &Path) -> Result<Users, CredentialsError> {
    let flag = "--users";
    let text = read_private(flag, path)?;
    let mut users: Vec<User> = Vec::new();
    for (n, line) in lines(&text, true) {
        let bad =
            |why: String| CredentialsError { flag, path: path.display().to_string(), why: format!("line {n}: {why}") };
        let mut parts = line.splitn(3, ':').map(str::trim);
        let (Some(user), Some(password), Some(robots)) = (parts.next(), parts.next(), parts.next()) else {
            return Err(bad("the line is not USER:PASSWORD:ROBOTS".into()));
        };
        check_user(user).map_err(bad)?;
        check_password(password).map_err(bad)?;
        let mut ids = Vec::new();
        for r in robots.split(',').map(str::trim) {
            let id = r.parse::<u32>().ok().filter(|id| (1..=MAX_ROBOTS as u32).contains(id)).ok_or_else(|| {
                bad(format!("ROBOTS: `{}` is not a robot id 1 to {MAX_ROBOTS}", crate::name::printable(r)))
            })?;
            if ids.contains(&id) {
                return Err(bad(format!("ROBOTS: robot {id} is named twice")));
            }
            ids.push(id);
        }
        if users.iter().any(|u| u.credentials.user == user) {
            return Err(bad(format!("user `{user}` has a line already; one line per host")));
        }
        if let Some(other) = users.iter().find(|u| u.robots.iter().any(|id| ids.contains(id))) {
            let id = ids.iter().find(|id| other.robots.contains(id)).copied().unwrap_or(0);
            return Err(bad(format!(
                "robot {id} is driven by user `{}` already; one robot has one host",
                other.credentials.user
            )));
        }
        users.push(User { credentials: Credentials { user: user.into(), password: password.into() }, robots: ids });
    }
    if users.is_empty() {
        return Err(CredentialsError {
            flag,
            path: path.display().to_string(),
            why: "it names no user: one line USER:PASSWORD:ROBOTS per host, for example `hostb:<password>:2,3`".into(),
        });
    }
    Ok(Users { path: path.to_path_buf(), users })
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn write(dir: &Path, name: &str, text: &str, mode: u32) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
        p
    }

    #[test]
    fn key_files_are_one_private_line_with_a_long_password() {
        let dir = tempfile::tempdir().unwrap();
        let good = write(dir.path(), "good", "\nformation:0123456789abcdef\n", 0o600);
        let k = read_key_file(&good).unwrap();
        assert_eq!((k.user.as_str(), k.password.as_str()), ("formation", "0123456789abcdef"));
        assert!(!format!("{k:?}").contains("0123"), "Debug shows no password");
        for (name, text, mode, says) in [
            ("open", "formation:0123456789abcdef\n", 0o644, "chmod 600"),
            ("short", "formation:short\n", 0o600, "at least 16"),
            // 18 bytes, 9 characters.
            ("bytes", "formation:ééééééééé\n", 0o600, "at least 16"),
            ("two", "a:0123456789abcdef\nb:0123456789abcdef\n", 0o600, "one line"),
            ("comment", "# host B\nformation:0123456789abcdef\n", 0o600, "one line"),
            ("colon", "formation0123456789abcdef\n", 0o600, "USER:PASSWORD"),
            ("user", "for mation:0123456789abcdef\n", 0o600, "USER `for mation`"),
        ] {
            let e = read_key_file(&write(dir.path(), name, text, mode)).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains(name) && e.contains("--key-file"), "{name}: {e}");
        }
        let big = write(dir.path(), "big", &"#".repeat(MAX_FILE_BYTES as usize + 1), 0o600);
        assert!(read_key_file(&big).unwrap_err().why.contains("longer than"));
        let e = read_key_file(dir.path()).unwrap_err();
        assert!(e.why.contains("not a regular file"), "{e}");
    }

    #[test]
    fn a_users_file_gives_each_host_its_robots_once() {
        let dir = tempfile::tempdir().unwrap();
        let text = "# who may join\nhostb:0123456789abcdef-b:2\n\nhostc : 0123456789abcdef-c : 3, 4\n";
        let u = read_users_file(&write(dir.path(), "users", text, 0o600)).unwrap();
        assert_eq!(u.users.len(), 2);
        assert_eq!(u.driver_of(4).map(|u| u.credentials.user.as_str()), Some("hostc"));
        assert_eq!(u.get("hostb").map(|u| u.robots.clone()), Some(vec![2]));
        assert!(u.driver_of(1).is_none());
        assert!(u.check_serves("--remote", &[2, 3, 4]).is_ok());
        let e = u.check_serves("--remote", &[2, 3, 4, 5]).unwrap_err().to_string();
        assert!(e.contains("robot 5"), "{e}");
        let e = u.check_serves("--remote", &[2, 3]).unwrap_err().to_string();
        assert!(e.contains("user `hostc` may drive robot 4"), "{e}");
        for (name, text, says) in [
            ("empty", "# nobody\n", "names no user"),
            ("two-parts", "hostb:0123456789abcdef-b\n", "line 1: the line is not USER:PASSWORD:ROBOTS"),
            ("robot0", "hostb:0123456789abcdef-b:0\n", "line 1: ROBOTS: `0` is not a robot id 1 to 16"),
            ("robot17", "hostb:0123456789abcdef-b:17\n", "`17` is not a robot id"),
            ("word", "hostb:0123456789abcdef-b:2,x\n", "`x` is not a robot id"),
            ("twice", "hostb:0123456789abcdef-b:2,2\n", "robot 2 is named twice"),
            (
                "shared",
                "hostb:0123456789abcdef-b:2\nhostc:0123456789abcdef-c:3,2\n",
                "line 2: robot 2 is driven by user `hostb`",
            ),
            (
                "user-twice",
                "hostb:0123456789abcdef-b:2\nhostb:0123456789abcdef-c:3\n",
                "line 2: user `hostb` has a line",
            ),
            ("short", "hostb:short:2\n", "at least 16"),
        ] {
            let e = read_users_file(&write(dir.path(), name, text, 0o600)).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains("--users") && e.contains(name), "{name}: {e}");
        }
        let e = read_users_file(&write(dir.path(), "open", text, 0o640)).unwrap_err().to_string();
        assert!(e.contains("chmod 600"), "{e}");
    }
}
