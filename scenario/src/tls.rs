//! The bridge's TLS files, read bounded and checked like key files (no cryptography here): the
//! CA certificate that signs every host's certificate (`--tls-ca`), this host's certificate
//! (`--tls-cert`) and its private key (`--tls-key`, mode 600), and which of them a side needs for
//! its `tls/` endpoints. The launcher checks them with these functions before it starts anything;
//! the bridge reads them again and hands Zenoh what it checked.

use crate::credentials::{CredentialsError, MAX_FILE_BYTES, read_private};
use std::path::{Path, PathBuf};

/// The TLS flags of one bridge (or of the launcher, which passes them to its serving bridge).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TlsFiles {
    /// `--tls-ca`: the certificate of the CA that signed the hosts' certificates (PEM).
    pub ca: Option<PathBuf>,
    /// `--tls-cert`: this host's certificate (PEM), signed by the CA.
    pub cert: Option<PathBuf>,
    /// `--tls-key`: this host's private key (PEM), mode 600.
    pub key: Option<PathBuf>,
    /// `--mtls` (the run's host only): every joining host must present a certificate that the CA
    /// signed; with `--users`, one whose common name is the host's user name.
    pub mtls: bool,
}

/// The checked contents of the TLS files (PEM text), for Zenoh.
#[derive(Clone, PartialEq, Eq)]
pub struct TlsPem {
    pub ca: Option<String>,
    pub cert: Option<String>,
    pub key: Option<String>,
    pub mtls: bool,
}

impl std::fmt::Debug for TlsPem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "TlsPem(ca: {}, cert: {}, key: <secret>, mtls: {})",
            self.ca.is_some(),
            self.cert.is_some(),
            self.mtls
        )
    }
}

/// Which side of the link: it decides which files a `tls/` endpoint needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TlsSide {
    /// The run's host: it proves itself with its certificate and key; with `--mtls` it checks the
    /// joining hosts' certificates against the CA.
    Listen,
    /// A joining host: it checks the run's host's certificate against the CA; it presents its own
    /// certificate and key if it has them (a run's host with `--mtls` requires them).
    Connect,
}

impl TlsFiles {
    /// Whether no TLS flag was given.
    pub fn is_empty(&self) -> bool {
        self.ca.is_none() && self.cert.is_none() && self.key.is_none() && !self.mtls
    }

    /// The flags again, as a bridge takes them (the launcher passes them to its serving bridge).
    pub fn args(&self) -> Vec<String> {
        let mut args = Vec::new();
        for (flag, path) in [("--tls-ca", &self.ca), ("--tls-cert", &self.cert), ("--tls-key", &self.key)] {
            if let Some(p) = path {
                args.extend([flag.to_string(), p.display().to_string()]);
            }
        }
        if self.mtls {
            args.push("--mtls".into());
        }
        args
    }

    /// Checks the flags against the endpoints (`flag` names them: `--listen`, `--connect`) and
    /// reads the files: `None` for TCP endpoints without any TLS flag. Endpoints are all `tls/` or
    /// all `tcp/` (a TCP endpoint beside TLS ones would let a host join in the clear); a TLS side
    /// needs the CA's certificate, the run's host its certificate and key, a joining host both or
    /// neither of them.
    pub fn load(
        &self,
        side: TlsSide,
        flag: &'static str,
        endpoints: &[String],
    ) -> Result<Option<TlsPem>, CredentialsError> {
        let tls: Vec<&String> = endpoints.iter().filter(|e| e.starts_with("tls/")).collect();
        let endpoint_error = |value: &str, why: String| CredentialsError { flag, path: value.to_string(), why };
        if tls.is_empty() {
            if self.is_empty() {
                return Ok(None);
            }
            let (given, _) = self.first_flag();
            let value = endpoints.first().map(String::as_str).unwrap_or("");
            return Err(endpoint_error(
                value,
                format!("{given} is for tls/ endpoints; use tls/ADDR:PORT, or leave out the --tls-* and --mtls flags"),
            ));
        }
        if let Some(tcp) = endpoints.iter().find(|e| !e.starts_with("tls/")) {
            return Err(endpoint_error(
                tcp,
                format!("TLS endpoints ({}) and others cannot be mixed: a host would join in the clear", tls[0]),
            ));
        }
        let need = |what: &str| endpoint_error(tls[0], format!("a TLS endpoint needs {what}"));
        let ca = match &self.ca {
            Some(p) => Some(read_certificate("--tls-ca", p)?),
            None => return Err(need("--tls-ca FILE: the certificate of the CA that signed the hosts' certificates")),
        };
        let (cert, key) = match (&self.cert, &self.key) {
            (Some(c), Some(k)) => (Some(read_certificate("--tls-cert", c)?), Some(read_private_key("--tls-key", k)?)),
            (None, None) if side == TlsSide::Connect => (None, None),
            (Some(_), None) => return Err(need("--tls-key FILE beside --tls-cert: this host's private key")),
            (None, Some(_)) => return Err(need("--tls-cert FILE beside --tls-key: this host's certificate")),
            (None, None) => {
                return Err(need("--tls-cert FILE and --tls-key FILE: the run's host's certificate and private key"));
            }
        };
        if self.mtls && side == TlsSide::Connect {
            return Err(endpoint_error(
                tls[0],
                "--mtls is the run's host's choice; a joining host presents --tls-cert and --tls-key".into(),
            ));
        }
        Ok(Some(TlsPem { ca, cert, key, mtls: self.mtls }))
    }

    fn first_flag(&self) -> (&'static str, Option<&Path>) {
        [("--tls-ca", &self.ca), ("--tls-cert", &self.cert), ("--tls-key", &self.key)]
            .into_iter()
            .find_map(|(f, p)| p.as_deref().map(|p| (f, Some(p))))
            .unwrap_or(("--mtls", None))
    }
}

/// Reads a file that may be public: a regular file of at most [`MAX_FILE_BYTES`], UTF-8.
fn read_public(flag: &'static str, path: &Path) -> Result<String, CredentialsError> {
    use std::io::Read;
    let bad = |why: String| CredentialsError { flag, path: path.display().to_string(), why };
    let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
    if !meta.is_file() {
        return Err(bad("not a regular file".into()));
    }
    let mut text = String::new();
    let file = std::fs::File::open(path).map_err(|e| bad(e.to_string()))?;
    file.take(MAX_FILE_BYTES + 1).read_to_string(&mut text).map_err(|e| bad(e.to_string()))?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(bad(format!("it is longer than {MAX_FILE_BYTES} bytes")));
    }
    Ok(text)
}

/// Reads a certificate file (`--tls-ca`, `--tls-cert`): PEM with at least one certificate.
pub fn read_certificate(flag: &'static str, path: &Path) -> Result<String, CredentialsError> {
    let text = read_public(flag, path)?;
    if !text.contains("-----BEGIN CERTIFICATE-----") {
        return Err(CredentialsError {
            flag,
            path: path.display().to_string(),
            why: "it holds no PEM certificate (-----BEGIN CERTIFICATE-----)".into(),
        });
    }
    Ok(text)
}

/// Reads a private key file (`--tls-key`): the owner's only (mode 600), PEM with a private key.
pub fn read_private_key(flag: &'static str, path: &Path) -> Result<String, CredentialsError> {
    let text = read_private(flag, path)?;
    let pem = text.lines().any(|l| l.starts_with("-----BEGIN ") && l.trim_end().ends_with("PRIVATE KEY-----"));
    if !pem {
        return Err(CredentialsError {
            flag,
            path: path.display().to_string(),
            why: "it holds no PEM private key (-----BEGIN PRIVATE KEY-----, RSA or EC)".into(),
        });
    }
    Ok(text)
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    const CERT: &str = "-----BEGIN CERTIFICATE-----\nMIIB\n-----END CERTIFICATE-----\n";
    const KEY: &str = "-----BEGIN PRIVATE KEY-----\nMIIE\n-----END PRIVATE KEY-----\n";

    fn write(dir: &Path, name: &str, text: &str, mode: u32) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
        p
    }

    #[test]
    fn tls_files_are_checked_like_key_files_and_name_flag_and_path() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let (ca, cert, key) =
            (write(d, "ca.pem", CERT, 0o644), write(d, "b.pem", CERT, 0o644), write(d, "b.key", KEY, 0o600));
        let files = TlsFiles { ca: Some(ca.clone()), cert: Some(cert.clone()), key: Some(key.clone()), mtls: true };
        let tls = vec!["tls/127.0.0.1:7447".to_string()];
        let pem = files.load(TlsSide::Listen, "--listen", &tls).unwrap().unwrap();
        assert!(pem.mtls && pem.key.as_deref() == Some(KEY));
        assert!(!format!("{pem:?}").contains("MIIE"), "Debug shows no key");
        assert_eq!(files.args().len(), 7);
        // TCP without flags: no TLS; with any flag: refused.
        let tcp = vec!["tcp/127.0.0.1:7447".to_string()];
        assert_eq!(TlsFiles::default().load(TlsSide::Connect, "--connect", &tcp).unwrap(), None);
        let e = files.load(TlsSide::Listen, "--listen", &tcp).unwrap_err().to_string();
        assert!(e.contains("--tls-ca is for tls/ endpoints") && e.contains("tcp/127.0.0.1:7447"), "{e}");
        let mixed = vec![tls[0].clone(), tcp[0].clone()];
        let e = files.load(TlsSide::Listen, "--listen", &mixed).unwrap_err().to_string();
        assert!(e.contains("cannot be mixed") && e.contains("`--listen tcp/127.0.0.1:7447`"), "{e}");
        // What each side needs.
        let joining = TlsFiles { ca: Some(ca.clone()), ..Default::default() };
        assert!(joining.load(TlsSide::Connect, "--connect", &tls).unwrap().unwrap().cert.is_none());
        let e = joining.load(TlsSide::Listen, "--listen", &tls).unwrap_err().to_string();
        assert!(e.contains("needs --tls-cert FILE and --tls-key FILE"), "{e}");
        let e = TlsFiles::default().load(TlsSide::Connect, "--connect", &tls).unwrap_err().to_string();
        assert!(e.contains("`--connect tls/127.0.0.1:7447`: a TLS endpoint needs --tls-ca"), "{e}");
        let half = TlsFiles { cert: Some(cert.clone()), ..joining.clone() };
        assert!(half.load(TlsSide::Connect, "--connect", &tls).unwrap_err().to_string().contains("--tls-key FILE"));
        let e = files.load(TlsSide::Connect, "--connect", &tls).unwrap_err().to_string();
        assert!(e.contains("--mtls is the run's host's"), "{e}");
        // The files themselves.
        let open_key = write(d, "open.key", KEY, 0o640);
        let not_pem = write(d, "junk.pem", "hello\n", 0o644);
        let not_pem_key = write(d, "junk.key", "hello\n", 0o600);
        let big = write(d, "big.pem", &"#".repeat(MAX_FILE_BYTES as usize + 1), 0o644);
        for (f, flag, path, says) in [
            (TlsFiles { key: Some(open_key.clone()), ..files.clone() }, "--tls-key", &open_key, "chmod 600"),
            (
                TlsFiles { key: Some(not_pem_key.clone()), ..files.clone() },
                "--tls-key",
                &not_pem_key,
                "no PEM private key",
            ),
            (TlsFiles { cert: Some(not_pem.clone()), ..files.clone() }, "--tls-cert", &not_pem, "no PEM certificate"),
            (TlsFiles { ca: Some(big.clone()), ..files.clone() }, "--tls-ca", &big, "longer than"),
            (
                TlsFiles { ca: Some(d.to_path_buf()), ..files.clone() },
                "--tls-ca",
                &d.to_path_buf(),
                "not a regular file",
            ),
        ] {
            let e = f.load(TlsSide::Listen, "--listen", &tls).unwrap_err().to_string();
            assert!(e.contains(flag) && e.contains(&path.display().to_string()) && e.contains(says), "{e}");
        }
    }
}
