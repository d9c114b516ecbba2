//! Who may join the run's host, and what each may do there: every holder of one shared key (the
//! simple mode, in which a key holder is trusted fully), or the hosts of a users file, each with
//! its own password and robots, held to them by Zenoh's access control on the run's host.

use crate::BridgeError;
use crate::net::{self, KeyFile, Side};
use scenario::credentials::{AccessFile, Users};
use scenario::tls::{TlsPem, TlsSide};
use serde_json::{Value, json};
use std::path::Path;
use std::time::Duration;

/// What the serving bridge checks joining hosts against.
#[derive(Debug, Clone)]
pub enum Access {
    /// `--key-file`: one key for every host; whoever holds it may do what any bridge may.
    Shared(KeyFile),
    /// `--users`: one line per host, `USER:PASSWORD:ROBOTS`; a host may drive its robots only.
    Users(Users),
}

impl Access {
    /// Reads and checks `file`; a users file also against the robots served (`--serve`).
    pub fn load(file: &AccessFile, serve: &[u32]) -> Result<Self, BridgeError> {
        match file {
            AccessFile::Key(p) => Ok(Self::Shared(KeyFile::load(p)?)),
            AccessFile::Users(p) => {
                let users = scenario::credentials::read_users_file(p)?;
                users.check_serves("--serve", serve)?;
                Ok(Self::Users(users))
            }
        }
    }

    /// The password that a joining session which says it is `user` proved to Zenoh, and that the
    /// run's host proves itself under; `None` for a user the run does not know.
    pub fn password(&self, user: &str) -> Option<&str> {
        match self {
            // Every holder of the key is the key's user (its line names one).
            Self::Shared(k) => Some(&k.password),
            Self::Users(u) => u.get(user).map(|u| u.credentials.password.as_str()),
        }
    }

    /// The serving bridge's Zenoh configuration. With a users file, Zenoh reads its dictionary
    /// from `dictionary` (see [`write_dictionary`]) when the session opens. With `tls`, its
    /// endpoints are TLS ones; with mutual TLS and a users file, a host is its user name and its
    /// certificate's common name together ([`acl`]).
    pub fn serve_config(
        &self,
        listen: &[String],
        dictionary: Option<&Path>,
        lease: Duration,
        tls: Option<&TlsPem>,
    ) -> Result<zenoh::Config, BridgeError> {
        let side = Side::Serve { listen: listen.to_vec() };
        let mtls = tls.is_some_and(|t| t.mtls);
        let mut cfg = match (self, dictionary) {
            (Self::Shared(key), _) => net::zenoh_config(&side, key, lease)?,
            (Self::Users(users), Some(dict)) => {
                let usrpwd = json!({ "dictionary_file": dict.display().to_string() });
                let mut cfg = net::config(&side, usrpwd, lease)?;
                cfg.insert_json5("access_control", &acl(users, mtls).to_string()).map_err(|e| BridgeError::Zenoh {
                    what: "configuration `access_control`".into(),
                    detail: e.to_string(),
                })?;
                cfg
            }
            (Self::Users(_), None) => {
                return Err(BridgeError::Zenoh {
                    what: "configuration".into(),
                    detail: "a users file needs its dictionary written first".into(),
                });
            }
        };
        crate::tls::apply(&mut cfg, TlsSide::Listen, tls)?;
        Ok(cfg)
    }
}

/// Writes Zenoh's user/password dictionary for `users` (`USER:PASSWORD` lines) into a new file of
/// mode 600 in the temporary folder; it is removed when the returned file is dropped, which the
/// serving bridge does as soon as its session is open.
pub fn write_dictionary(users: &Users) -> Result<tempfile::NamedTempFile, BridgeError> {
    use std::io::Write;
    let io =
        |e: std::io::Error| BridgeError::Zenoh { what: "write the users' dictionary".into(), detail: e.to_string() };
    // tempfile creates it new (O_EXCL), mode 600.
    let mut f = tempfile::Builder::new().prefix(".formation-users-").tempfile().map_err(io)?;
    for u in &users.users {
        writeln!(f, "{}:{}", u.credentials.user, u.credentials.password).map_err(io)?;
    }
    f.flush().map_err(io)?;
    Ok(f)
}

fn rule(id: &str, flow: &str, messages: &[&str], keys: &[String]) -> Value {
    json!({ "id": id, "flows": [flow], "messages": messages, "key_exprs": keys, "permission": "allow" })
}

/// Zenoh's access control for a users file, default deny. Every user may subscribe, ask for the
/// run and for tokens anywhere under `formation/`; each may publish only its robots' commands and
/// declare only its robots' agent tokens; none may answer questions, publish sensing, the end of
/// a run, owner or run tokens (only the run's host's own session does, and it is no transport
/// face, so no rule binds it). Towards a user go only its robots' sensing, the end of the run, the
/// answers to its questions, and the owner and run tokens: it cannot read another host's robots.
/// With `mtls` (mutual TLS), a user's rules apply only to a session whose TLS certificate's common
/// name is the user's name too: a host that holds another's password but not its certificate
/// matches no subject, and is denied everything.
pub fn acl(users: &Users, mtls: bool) -> Value {
    let all = vec!["formation/**".to_string()];
    let tokens = vec!["formation/owner/**".to_string(), "formation/run/**".to_string()];
    let mut rules = vec![
        rule("in-read", "ingress", &["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"], &all),
        rule("in-ask", "ingress", &["query"], &[net::keys::RUN.to_string()]),
        rule(
            "out-routes",
            "egress",
            &["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber", "query", "liveliness_query"],
            &all,
        ),
        rule("out-tokens", "egress", &["liveliness_token"], &tokens),
        rule("out-replies", "egress", &["reply"], &[vec![net::keys::RUN.to_string()], tokens.clone()].concat()),
        rule("out-end", "egress", &["put"], &["formation/end/**".to_string()]),
    ];
    let common: Vec<String> = rules.iter().filter_map(|r| r["id"].as_str().map(String::from)).collect();
    let (mut subjects, mut policies) = (Vec::new(), Vec::new());
    for u in &users.users {
        let name = &u.credentials.user;
        let each = |pattern: &str| u.robots.iter().map(|r| pattern.replace("{}", &r.to_string())).collect::<Vec<_>>();
        let own = [format!("in-{name}-commands"), format!("in-{name}-tokens"), format!("out-{name}-sensing")];
        rules.push(rule(&own[0], "ingress", &["put"], &each("formation/command/{}/**")));
        rules.push(rule(&own[1], "ingress", &["liveliness_token"], &each("formation/agent/{}/**")));
        rules.push(rule(&own[2], "egress", &["put"], &each("formation/sensing/{}/**")));
        let subject = if mtls {
            json!({ "id": format!("user-{name}"), "usernames": [name], "cert_common_names": [name] })
        } else {
            json!({ "id": format!("user-{name}"), "usernames": [name] })
        };
        subjects.push(subject);
        let rules_of: Vec<String> = common.iter().cloned().chain(own).collect();
        policies.push(json!({ "rules": rules_of, "subjects": [format!("user-{name}")] }));
    }
    json!({ "enabled": true, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies })
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use std::time::Instant;
    use zenoh::Wait;

    const B: &str = "0123456789abcdef-host-b";
    const C: &str = "0123456789abcdef-host-c";

    fn users(dir: &Path) -> Users {
        use std::os::unix::fs::PermissionsExt;
        let p = dir.join("users");
        std::fs::write(&p, format!("hostb:{B}:2\nhostc:{C}:3\n")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
        scenario::credentials::read_users_file(&p).unwrap()
    }

    fn client(endpoint: &str, user: &str, password: &str) -> Option<zenoh::Session> {
        let usrpwd = json!({ "user": user, "password": password });
        net::open(net::config(&Side::Join { connect: vec![endpoint.into()] }, usrpwd, net::DEFAULT_LEASE).unwrap()).ok()
    }

    /// Waits (at most 10 s) until `done`.
    fn until(done: impl Fn() -> bool) -> bool {
        let start = Instant::now();
        while !done() && start.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
        done()
    }

    type Seen = std::sync::Arc<std::sync::Mutex<Vec<String>>>;

    fn record(seen: &Seen) -> impl Fn(zenoh::sample::Sample) + Send + Sync + 'static {
        let seen = seen.clone();
        move |s| seen.lock().unwrap().push(format!("{:?} {}", s.kind(), s.key_expr()))
    }

    fn has(seen: &Seen, what: &str) -> bool {
        seen.lock().unwrap().iter().any(|s| s.contains(what))
    }

    #[test]
    fn with_mutual_tls_a_host_is_its_user_and_its_certificates_common_name() {
        let dir = tempfile::tempdir().unwrap();
        let u = users(dir.path());
        assert!(acl(&u, false)["subjects"][0].get("cert_common_names").is_none());
        let m = acl(&u, true);
        assert_eq!(
            m["subjects"][0],
            json!({ "id": "user-hostb", "usernames": ["hostb"], "cert_common_names": ["hostb"] })
        );
        assert_eq!(m["subjects"][1]["cert_common_names"], json!(["hostc"]));
        let mut cfg = zenoh::Config::default();
        cfg.insert_json5("access_control", &m.to_string()).unwrap();
    }

    #[test]
    fn each_user_may_drive_its_own_robots_only_and_read_only_their_sensing() {
        let dir = tempfile::tempdir().unwrap();
        let users = users(dir.path());
        let access = Access::Users(users.clone());
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let dict = write_dictionary(&users).unwrap();
        let router = net::open(
            access.serve_config(std::slice::from_ref(&endpoint), Some(dict.path()), net::DEFAULT_LEASE, None).unwrap(),
        );
        let router = router.unwrap();
        let dict_path = dict.path().to_path_buf();
        drop(dict);
        assert!(!dict_path.exists(), "the dictionary outlived the opening");
        // The run's host's side: commands, agent tokens, and the run's description.
        let (commands, tokens, at_b, at_b_tokens, at_c) =
            (Seen::default(), Seen::default(), Seen::default(), Seen::default(), Seen::default());
        let _c = router.declare_subscriber("formation/command/**").callback(record(&commands)).wait().unwrap();
        let _t = router.liveliness().declare_subscriber("formation/**").callback(record(&tokens)).wait().unwrap();
        let _q = router
            .declare_queryable(net::keys::RUN)
            .callback(|q| {
                let _ = q.reply(net::keys::RUN, b"the run's host".to_vec()).wait();
            })
            .wait()
            .unwrap();
        let b = client(&endpoint, "hostb", B).expect("hostb's key is let in");
        let c = client(&endpoint, "hostc", C).expect("hostc's key is let in");
        assert!(client(&endpoint, "hostb", C).is_none(), "hostb with hostc's password was let in");
        let b_reader = client(&endpoint, "hostb", B).unwrap();
        let _bs = b_reader.declare_subscriber("formation/**").callback(record(&at_b)).wait().unwrap();
        let _bt = b.liveliness().declare_subscriber("formation/**").callback(record(&at_b_tokens)).wait().unwrap();
        // hostc reads in a session of its own (a session sees its own puts, allowed or not).
        let c_reader = client(&endpoint, "hostc", C).unwrap();
        let _cs = c_reader.declare_subscriber("formation/**").callback(record(&at_c)).wait().unwrap();
        // hostc tries robot 2's keys and the run's host's own, first; then does what it may.
        let forged_run = |q: zenoh::query::Query| {
            let _ = q.reply(net::keys::RUN, b"forged".to_vec()).wait();
        };
        let _fake = c.declare_queryable(net::keys::RUN).callback(forged_run).wait().unwrap();
        let squat = c.liveliness().declare_token("formation/agent/2/hostc/0000000000000001/1/00").wait().unwrap();
        let forged_owner = c.liveliness().declare_token("formation/owner/3/hostc/0000000000000001/1/00").wait();
        let wide = c.liveliness().declare_token("formation/agent/**").wait();
        for key in [
            "formation/command/2/hostb/0000000000000002",
            "formation/sensing/2/0000000000000002",
            "formation/end/0000000000000002",
        ] {
            let p = c.declare_publisher(key).wait().unwrap();
            p.put(b"forged".to_vec()).wait().unwrap();
        }
        let own = c.declare_publisher("formation/command/3/hostc/0000000000000001").wait().unwrap();
        own.put(b"ok".to_vec()).wait().unwrap();
        let _own_token = c.liveliness().declare_token("formation/agent/3/hostc/0000000000000001/1/00").wait().unwrap();
        let b_own = b.declare_publisher("formation/command/2/hostb/0000000000000002").wait().unwrap();
        // The run's host publishes both robots' sensing.
        let sensing: Vec<_> =
            [(2, 2), (3, 1)].map(|(r, i)| router.declare_publisher(net::keys::sensing(r, i)).wait().unwrap()).into();
        assert!(
            until(|| {
                let _ = b_own.put(b"ok".to_vec()).wait();
                has(&commands, "command/2/hostb")
            }),
            "hostb's command for robot 2 never arrived: {commands:?}"
        );
        assert!(until(|| has(&commands, "command/3/hostc")), "hostc's command for its own robot 3: {commands:?}");
        assert!(until(|| has(&tokens, "agent/3/hostc")), "hostc's own token: {tokens:?}");
        let sensed = until(|| {
            sensing.iter().for_each(|p| p.put(b"sensing".to_vec()).wait().unwrap());
            has(&at_b, "sensing/2/") && has(&at_c, "sensing/3/")
        });
        assert!(sensed, "b: {at_b:?}\nc: {at_c:?}");
        // A question for the run reaches the run's host alone.
        let answers: Vec<Vec<u8>> = b
            .get(net::keys::RUN)
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(2))
            .wait()
            .unwrap()
            .iter()
            .filter_map(|r| r.result().ok().map(|s| s.payload().to_bytes().to_vec()))
            .collect();
        assert_eq!(answers, vec![b"the run's host".to_vec()]);
        std::thread::sleep(Duration::from_millis(300));
        let list = |seen: &Seen| seen.lock().unwrap().clone();
        // What hostc was not allowed never arrived anywhere: robot 2's commands are hostb's alone,
        // no token of hostc's but its robot's, no forged sensing or end reached hostb.
        let commands = list(&commands);
        assert!(
            commands.iter().all(|k| k == "Put formation/command/2/hostb/0000000000000002"
                || k == "Put formation/command/3/hostc/0000000000000001"),
            "{commands:?}"
        );
        assert!(list(&tokens).iter().all(|k| k.contains("agent/3/hostc")), "{:?}", list(&tokens));
        let at_b = list(&at_b);
        assert!(at_b.iter().all(|k| k == "Put formation/sensing/2/0000000000000002"), "hostb saw: {at_b:?}");
        assert!(list(&at_b_tokens).iter().all(|k| !k.contains("hostc")), "hostb saw: {:?}", list(&at_b_tokens));
        // hostc reads its robot's sensing, not robot 2's, nor hostb's commands.
        let at_c = list(&at_c);
        assert!(at_c.iter().all(|k| k == "Put formation/sensing/3/0000000000000001"), "hostc saw: {at_c:?}");
        drop((squat, forged_owner, wide));
        for s in [b, b_reader, c, c_reader, router] {
            let _ = s.close().wait();
        }
    }
}
