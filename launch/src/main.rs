//! `launch`: runs the formation (default), or `launch report DIR` rebuilds a run folder. Thin: it
//! parses the command line ([`launch::cli::Cli`]) and calls the library ([`launch::cli::run`]),
//! which says what the exit codes mean.

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    // `launch … | head`: a closed standard output must not end the run (its children and shared
    // memory would be left to the kernel): writes to it fail with EPIPE, which `say!` ignores.
    // SAFETY: setting a signal's disposition before any thread is started.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_IGN) };
    ipc::catch_termination_and_hangup();
    let cli = launch::cli::Cli::parse();
    ipc::cli::quiet_iceoryx2();
    launch::cli::run(cli)
}
