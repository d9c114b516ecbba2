//! `agent --id N [--domain NAME]`: robot N's controller process.

use clap::Parser;

/// Robot N's controller: joins the run live in DOMAIN and drives robot N.
#[derive(Parser, Debug)]
#[command(name = "agent", version, about)]
struct Args {
    /// Robot id (1-based, as in the scenario's `[[robots]]` order).
    #[arg(long)]
    id: u32,
    /// The run's domain (its iceoryx2 prefix).
    #[arg(long, default_value = shared::ipc::DEFAULT_DOMAIN)]
    domain: String,
    /// How the samples of the cycle travel: iceoryx2 (the system), or the benchmark's socket
    /// baselines (baseline: Unix stream sockets with bincode; floor: Unix datagrams, raw bytes).
    #[arg(long, default_value = "iceoryx2", value_parser = clap::value_parser!(shared::sockets::Transport), hide = true)]
    transport: shared::sockets::Transport,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    match agents::run_with(args.id, &args.domain, args.transport) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {}: error: {e}", args.id);
            std::process::ExitCode::FAILURE
        }
    }
}
