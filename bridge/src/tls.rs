//! Zenoh's TLS transport for the bridge: the checked PEM files ([`scenario::tls`]) into Zenoh's
//! `transport/link/tls` section (as base64 of what was checked, so no file is read twice), the
//! server's name checked on connect, mutual TLS on the run's host with `--mtls`, and a TLS
//! handshake bounded in time on the listening endpoints.

use crate::BridgeError;
use base64::Engine;
use scenario::tls::{TlsPem, TlsSide};
use std::time::Duration;

/// How long the run's host gives an incoming TLS handshake (Zenoh's default is 10 s): as long as
/// Zenoh's own handshake gets after it ([`crate::net::ACCEPT_TIMEOUT`]).
pub const TLS_HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(2);

fn b64(text: &str) -> String {
    base64::engine::general_purpose::STANDARD.encode(text.as_bytes())
}

/// The `transport/link/tls` section for `side`.
pub fn section(side: TlsSide, pem: &TlsPem) -> serde_json::Value {
    let mut tls = serde_json::Map::new();
    let mut put = |k: &str, v: serde_json::Value| {
        tls.insert(k.to_string(), v);
    };
    if let Some(ca) = &pem.ca {
        put("root_ca_certificate_base64", b64(ca).into());
    }
    let (cert_key, key_key) = match side {
        TlsSide::Listen => ("listen_certificate_base64", "listen_private_key_base64"),
        TlsSide::Connect => ("connect_certificate_base64", "connect_private_key_base64"),
    };
    if let (Some(cert), Some(key)) = (&pem.cert, &pem.key) {
        put(cert_key, b64(cert).into());
        put(key_key, b64(key).into());
    }
    // The run's host demands the joining hosts' certificates with --mtls; a joining host presents
    // its own whenever it has one (Zenoh's client sends a certificate only with enable_mtls).
    let mtls = match side {
        TlsSide::Listen => pem.mtls,
        TlsSide::Connect => pem.cert.is_some(),
    };
    put("enable_mtls", mtls.into());
    // A joining host checks that the run's host's certificate names the address it connects to.
    put("verify_name_on_connect", true.into());
    // A link whose certificate expires is closed then, not kept for the rest of its life.
    put("close_link_on_expiration", true.into());
    serde_json::Value::Object(tls)
}

/// Sets Zenoh's TLS section in `cfg` (nothing for TCP endpoints: `pem` is `None`).
pub fn apply(cfg: &mut zenoh::Config, side: TlsSide, pem: Option<&TlsPem>) -> Result<(), BridgeError> {
    let Some(pem) = pem else {
        return Ok(());
    };
    cfg.insert_json5("transport/link/tls", &section(side, pem).to_string())
        .map_err(|e| BridgeError::Zenoh { what: "configuration `transport/link/tls`".into(), detail: e.to_string() })
}

/// A listening endpoint as Zenoh takes it: a `tls/` one with the handshake bounded
/// ([`TLS_HANDSHAKE_TIMEOUT`]) unless the endpoint sets it itself.
pub fn listen_endpoint(endpoint: &str) -> String {
    if !endpoint.starts_with("tls/") || endpoint.contains("tls_handshake_timeout_ms") {
        return endpoint.to_string();
    }
    let sep = if endpoint.contains('#') { ';' } else { '#' };
    format!("{endpoint}{sep}tls_handshake_timeout_ms={}", TLS_HANDSHAKE_TIMEOUT.as_millis())
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn pem(cert: bool, mtls: bool) -> TlsPem {
        TlsPem { ca: Some("CA".into()), cert: cert.then(|| "CERT".into()), key: cert.then(|| "KEY".into()), mtls }
    }

    #[test]
    fn each_side_gets_its_own_keys_of_the_tls_section() {
        let s = section(TlsSide::Listen, &pem(true, true));
        assert_eq!(s["root_ca_certificate_base64"], b64("CA"));
        assert_eq!(s["listen_certificate_base64"], b64("CERT"));
        assert_eq!(s["listen_private_key_base64"], b64("KEY"));
        assert_eq!((s["enable_mtls"].as_bool(), s["verify_name_on_connect"].as_bool()), (Some(true), Some(true)));
        assert!(s.get("connect_certificate_base64").is_none());
        let c = section(TlsSide::Connect, &pem(true, false));
        assert_eq!(c["connect_private_key_base64"], b64("KEY"));
        assert_eq!(c["enable_mtls"].as_bool(), Some(true), "a joining host with a certificate presents it");
        assert_eq!(section(TlsSide::Connect, &pem(false, false))["enable_mtls"].as_bool(), Some(false));
        // Zenoh takes the section as it is.
        let mut cfg = zenoh::Config::default();
        apply(&mut cfg, TlsSide::Listen, Some(&pem(true, true))).unwrap();
        assert_eq!(cfg.get_json("transport/link/tls/enable_mtls").unwrap(), "true");
    }

    #[test]
    fn tls_listeners_bound_their_handshake() {
        assert_eq!(listen_endpoint("tcp/127.0.0.1:7447"), "tcp/127.0.0.1:7447");
        assert_eq!(listen_endpoint("tls/127.0.0.1:7447"), "tls/127.0.0.1:7447#tls_handshake_timeout_ms=2000");
        assert_eq!(listen_endpoint("tls/h:1#a=b"), "tls/h:1#a=b;tls_handshake_timeout_ms=2000");
        assert_eq!(listen_endpoint("tls/h:1#tls_handshake_timeout_ms=5"), "tls/h:1#tls_handshake_timeout_ms=5");
    }
}
