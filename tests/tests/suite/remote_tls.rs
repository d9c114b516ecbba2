//! Agents on other hosts over TLS (`launch --remote … --listen tls/ADDR:PORT`), across real
//! processes on loopback: certificates made by the test with the `openssl` command, bridges
//! without the run's CA refused, with mutual TLS a host's certificate as its identity for the
//! access control, and a run over TLS bit for bit the local lockstep run.

use crate::remote_support::*;
use messages::plant_to_launch::CommandSource;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use tests::*;

/// A certificate and its private key (mode 600).
struct Pair {
    cert: PathBuf,
    key: PathBuf,
}

fn openssl(args: &[&str]) {
    let out = Command::new("openssl").args(args).output();
    let out = out.unwrap_or_else(|e| panic!("the `openssl` command is needed to make the test's certificates: {e}"));
    assert!(out.status.success(), "openssl {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// A CA of its own, `CN=<name>`, valid for two days.
fn ca(dir: &Path, name: &str) -> Pair {
    let (cert, key) = (dir.join(format!("{name}.pem")), dir.join(format!("{name}.key")));
    openssl(&[
        "req",
        "-x509",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
        "-days",
        "2",
        "-subj",
        &format!("/CN={name}"),
        "-addext",
        "basicConstraints=critical,CA:TRUE",
        "-addext",
        "keyUsage=critical,keyCertSign,cRLSign",
        "-keyout",
        key.to_str().unwrap(),
        "-out",
        cert.to_str().unwrap(),
    ]);
    Pair { cert, key }
}

/// A host's certificate signed by `ca`: `CN=<name>`, naming 127.0.0.1 and localhost; its key of
/// mode 600.
fn host(dir: &Path, ca: &Pair, name: &str) -> Pair {
    use std::os::unix::fs::PermissionsExt;
    let stem = format!("{name}-by-{}", ca.cert.file_stem().unwrap().to_str().unwrap());
    let [cert, key, csr, ext] = ["pem", "key", "csr", "ext"].map(|e| dir.join(format!("{stem}.{e}")));
    std::fs::write(
        &ext,
        "basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n\
         subjectAltName=IP:127.0.0.1,DNS:localhost\n",
    )
    .unwrap();
    openssl(&[
        "req",
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
        "-subj",
        &format!("/CN={name}"),
        "-keyout",
        key.to_str().unwrap(),
        "-out",
        csr.to_str().unwrap(),
    ]);
    openssl(&[
        "x509",
        "-req",
        "-in",
        csr.to_str().unwrap(),
        "-CA",
        ca.cert.to_str().unwrap(),
        "-CAkey",
        ca.key.to_str().unwrap(),
        "-CAcreateserial",
        "-days",
        "2",
        "-extfile",
        ext.to_str().unwrap(),
        "-out",
        cert.to_str().unwrap(),
    ]);
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    Pair { cert, key }
}

/// `--tls-ca CA` and, with `pair`, `--tls-cert` and `--tls-key`.
fn tls_flags(ca: &Path, pair: Option<&Pair>) -> Vec<String> {
    let mut v = vec!["--tls-ca".to_string(), ca.display().to_string()];
    if let Some(p) = pair {
        v.extend(["--tls-cert".into(), p.cert.display().to_string(), "--tls-key".into(), p.key.display().to_string()]);
    }
    v
}

/// `bridge --connect ENDPOINT --key-file KEY --host HOST --join-timeout T` and `extra`.
fn bridge(domain: &str, endpoint: &str, key: &Path, host: &str, join_timeout: &str, extra: &[String]) -> Watched {
    let mut cmd = Command::new(bin("bridge"));
    cmd.args(["--domain", domain, "--connect", endpoint, "--key-file"]).arg(key);
    cmd.args(["--host", host, "--join-timeout", join_timeout]).args(extra);
    Watched::spawn(cmd, &format!("bridge --domain {domain}"))
}

/// The launcher's arguments for a run over TLS on `endpoint` (`access` is `--key-file` or
/// `--users`), the run's host's certificate `run_host`, mutual TLS with `mtls`.
fn tls_args(
    duration: &str,
    endpoint: &str,
    access: (&str, &Path),
    ca: &Path,
    run_host: &Pair,
    mtls: bool,
    out: &Path,
) -> Vec<String> {
    let mut args = remote_args("lockstep", duration, "2,3", endpoint, access.1, out);
    let k = args.iter().position(|a| a == "--key-file").unwrap();
    args[k] = access.0.into();
    args.extend(tls_flags(ca, Some(run_host)));
    if mtls {
        args.push("--mtls".into());
    }
    args
}

fn refused(f: &Finished, what: &str) {
    assert_eq!(f.status.code(), Some(1), "{what}: {}", f.stderr);
    assert!(!f.stderr.contains("the run ended"), "{what}: {}", f.stderr);
}

/// Robots 2 and 3 were driven by fresh commands on every tick, and the trajectory is the local
/// lockstep run's bit for bit. As in `remote::remote_agents_give_the_local_lockstep_trajectory_bit_for_bit`:
/// a loaded machine can drop a sample on the way (the sensing publisher drops rather than block),
/// in lockstep too; then the robot is held, the recording and the summary say so alike, and the
/// trajectory is not compared.
fn assert_bit_for_bit(out: &Path, local: &Path) {
    let s = summary(out);
    assert_eq!(s["complete"], true);
    let count = |key: &str| s[key].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).sum::<u64>();
    let (held, stopped) = (count("held_ticks_per_robot"), count("stopped_ticks_per_robot"));
    if held + stopped > 0 {
        let not_fresh: usize = (1..=3).map(|r| not_fresh(&sources(out, r)).len()).sum();
        assert_eq!(not_fresh as u64, held + stopped, "the summary counts what run.bin holds");
        println!("{held} held, {stopped} stopped on this machine (a sample dropped under load); not compared");
        return;
    }
    for robot in [2, 3] {
        let s = sources(out, robot);
        assert!(!s.is_empty() && s.iter().all(|s| *s == CommandSource::Fresh), "robot {robot}: {:?}", not_fresh(&s));
    }
    let got = std::fs::read(out.join("poses.csv")).unwrap();
    assert!(got == std::fs::read(local.join("poses.csv")).unwrap(), "poses.csv differs from the local run's");
}

#[test]
fn a_bridge_without_the_runs_ca_is_refused_and_one_with_it_drives_bit_for_bit() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let (run_ca, other_ca) = (ca(d, "run-ca"), ca(d, "other-ca"));
    let (run_host, hostb, stranger) =
        (host(d, &run_ca, "runhost"), host(d, &run_ca, "hostb"), host(d, &other_ca, "hostb"));
    let key = key_file(d, "key", "0123456789abcdef-tls-key");
    let local = d.join("local");
    local_lockstep(&local, "6");
    let (a, b) = (unique_domain("tlsA"), unique_domain("tlsB"));
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let out = d.join("run");
    let args = tls_args("6", &endpoint, ("--key-file", &key), &run_ca.cert, &run_host, true, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    // Trusting another CA, the joining bridge refuses the run's host's certificate.
    let f = bridge(&b, &endpoint, &key, "hostb", "4", &tls_flags(&other_ca.cert, Some(&hostb))).wait(WATCHDOG);
    refused(&f, "a bridge that trusts another CA");
    assert!(f.stderr.contains("did not complete the TLS and Zenoh handshakes within 4 s"), "{}", f.stderr);
    assert_domain_clean(&b);
    // With --mtls the run's host refuses a certificate of another CA, and a bridge without one.
    let f = bridge(&b, &endpoint, &key, "hostb", "4", &tls_flags(&run_ca.cert, Some(&stranger))).wait(WATCHDOG);
    refused(&f, "a certificate of another CA");
    let f = bridge(&b, &endpoint, &key, "hostb", "4", &tls_flags(&run_ca.cert, None)).wait(WATCHDOG);
    refused(&f, "no certificate");
    // Nor does anything join in the clear on the TLS port.
    let tcp = endpoint.replacen("tls/", "tcp/", 1);
    let f = bridge(&b, &tcp, &key, "hostb", "4", &[]).wait(WATCHDOG);
    refused(&f, "plain TCP");
    assert_domain_clean(&b);
    // Bad TLS files are bad input, naming the flag and the file.
    use std::os::unix::fs::PermissionsExt;
    let open_key = d.join("open.key");
    std::fs::copy(&hostb.key, &open_key).unwrap();
    std::fs::set_permissions(&open_key, std::fs::Permissions::from_mode(0o644)).unwrap();
    let mut flags = tls_flags(&run_ca.cert, Some(&hostb));
    flags[5] = open_key.display().to_string();
    let f = bridge(&b, &endpoint, &key, "hostb", "4", &flags).wait(WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(
        f.stderr.contains("--tls-key") && f.stderr.contains("open.key") && f.stderr.contains("chmod 600"),
        "{}",
        f.stderr
    );
    let f = bridge(&b, &endpoint, &key, "hostb", "4", &[]).wait(WATCHDOG);
    // (A tls/ endpoint without --tls-ca.)
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("needs --tls-ca"), "{}", f.stderr);
    assert_domain_clean(&b);
    // The bridge with the CA's certificate and its own joins, and the run is the local one's.
    let joined = bridge(&b, &endpoint, &key, "hostb", "20", &tls_flags(&run_ca.cert, Some(&hostb)));
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    let launched = run.wait(WATCHDOG);
    let bridged = joined.wait(Duration::from_secs(30));
    for agent in agents {
        ok(&agent.wait(Duration::from_secs(30)), "agent");
    }
    ok(&launched, "run over TLS");
    ok(&bridged, "bridge over TLS");
    assert_bit_for_bit(&out, &local);
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}

const PB: &str = "0123456789abcdef-tls-b";
const PC: &str = "0123456789abcdef-tls-c";

#[test]
fn with_mtls_a_certificate_of_another_host_cannot_drive_this_hosts_robots() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let run_ca = ca(d, "run-ca");
    let (run_host, cert_b, cert_c) =
        (host(d, &run_ca, "runhost"), host(d, &run_ca, "hostb"), host(d, &run_ca, "hostc"));
    let users = users_file(d, "users", &[("hostb", PB, "2"), ("hostc", PC, "3")]);
    let (key_b, key_c) = (user_key_file(d, "key-b", "hostb", PB), user_key_file(d, "key-c", "hostc", PC));
    let local = d.join("local");
    local_lockstep(&local, "6");
    let (a, b, c, t) = (unique_domain("mtlsA"), unique_domain("mtlsB"), unique_domain("mtlsC"), unique_domain("mtlsT"));
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let out = d.join("run");
    let args = tls_args("6", &endpoint, ("--users", &users), &run_ca.cert, &run_host, true, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    // Host C holds host B's password (stolen) but presents its own certificate, and asks to
    // drive robot 2: the access control knows no host that is hostb by its password and hostc by
    // its certificate, so it is denied everything and never gets the run; no agent is started.
    let mut thief_flags = tls_flags(&run_ca.cert, Some(&cert_c));
    thief_flags.extend(["--agent".into(), "2".into()]);
    let thief = bridge(&t, &endpoint, &key_b, "hostc", "4", &thief_flags).wait(WATCHDOG);
    refused(&thief, "host B's password with host C's certificate");
    assert!(thief.stderr.contains("no bridge answered"), "{}", thief.stderr);
    assert!(!thief.stderr.contains("agent 2:"), "an agent was started: {}", thief.stderr);
    assert_domain_clean(&t);
    // B and C, each with its own password and certificate, drive their robots: every tick fresh,
    // bit for bit.
    let bridge_b = bridge(&b, &endpoint, &key_b, "hostb", "20", &tls_flags(&run_ca.cert, Some(&cert_b)));
    let bridge_c = bridge(&c, &endpoint, &key_c, "hostc", "20", &tls_flags(&run_ca.cert, Some(&cert_c)));
    let agents = [start_agent(2, &b), start_agent(3, &c)];
    let launched = run.wait(WATCHDOG);
    let (bridged_b, bridged_c) = (bridge_b.wait(Duration::from_secs(30)), bridge_c.wait(Duration::from_secs(30)));
    for agent in agents {
        ok(&agent.wait(Duration::from_secs(30)), "agent");
    }
    ok(&launched, "run over mutual TLS");
    ok(&bridged_b, "bridge B");
    ok(&bridged_c, "bridge C");
    assert!(!launched.stderr.contains("refused agent 2's token"), "{}", launched.stderr);
    assert_bit_for_bit(&out, &local);
    for dom in [&a, &b, &c] {
        assert_domain_clean(dom);
    }
}

#[test]
fn a_run_over_tls_without_mtls_gives_the_lockstep_trajectory_bit_for_bit() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let run_ca = ca(d, "run-ca");
    let run_host = host(d, &run_ca, "runhost");
    let key = key_file(d, "key", "0123456789abcdef-tls-only");
    let local = d.join("local");
    local_lockstep(&local, "8");
    let (a, b) = (unique_domain("tlsOnlyA"), unique_domain("tlsOnlyB"));
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    let out = d.join("run");
    let args = tls_args("8", &endpoint, ("--key-file", &key), &run_ca.cert, &run_host, false, &out);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = start_launch(&args, &a);
    // The joining host checks the run's host's certificate only; it presents none.
    let joined = bridge(&b, &endpoint, &key, "hostb", "20", &tls_flags(&run_ca.cert, None));
    let agents = [start_agent(2, &b), start_agent(3, &b)];
    let launched = run.wait(WATCHDOG);
    let bridged = joined.wait(Duration::from_secs(30));
    for agent in agents {
        ok(&agent.wait(Duration::from_secs(30)), "agent");
    }
    ok(&launched, "run over TLS");
    ok(&bridged, "bridge over TLS");
    assert!(bridged.stderr.contains("the run ended (stop)"), "{}", bridged.stderr);
    assert_bit_for_bit(&out, &local);
    // The launcher refuses TLS flags it cannot use, before anything starts (exit 2).
    let tcp = endpoint.replacen("tls/", "tcp/", 1);
    let bad = tls_args("8", &tcp, ("--key-file", &key), &run_ca.cert, &run_host, false, &d.join("run2"));
    let bad: Vec<&str> = bad.iter().map(String::as_str).collect();
    let f = launch(&bad, &a, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("--tls-ca is for tls/ endpoints"), "{}", f.stderr);
    assert_domain_clean(&a);
    assert_domain_clean(&b);
}
