//! Per-host users across real processes: `launch --remote 2,3 --users FILE` on the run's host,
//! hosts B and C each with a key file of their own line, and a hostile key holder of C's line who
//! goes for B's robot. Over loopback TCP, with a watchdog; asserts on the recording.

use crate::remote_support::*;
use tests::*;

pub(crate) const PB: &str = "0123456789abcdef-users-b";
pub(crate) const PC: &str = "0123456789abcdef-users-c";

#[test]
fn a_users_file_that_leaves_a_served_robot_without_a_host_is_refused_before_anything_starts() {
    let _cpu = shared_cpu();
    let tmp = tempfile::tempdir().unwrap();
    let users = users_file(tmp.path(), "users", &[("hostb", PB, "2")]);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let a = unique_domain("usersBad");
    let mut args = remote_args("lockstep", "4", "2,3", &endpoint, &users, &tmp.path().join("run"));
    let k = args.iter().position(|a| a == "--key-file").unwrap();
    args[k] = "--users".into();
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let f = launch(&args, &a, WATCHDOG);
    assert_eq!(f.status.code(), Some(2), "{}", f.stderr);
    assert!(f.stderr.contains("--users") && f.stderr.contains("no user may drive robot 3"), "{}", f.stderr);
    assert!(!tmp.path().join("run").join("run.bin").exists());
    assert_domain_clean(&a);
}
