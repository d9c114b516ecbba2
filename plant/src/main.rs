//! `plant [--domain NAME]`: the simulator process of the run live in the domain.

use clap::Parser;

/// The simulator: integrates the robots of the run live in DOMAIN and plays their sensor.
#[derive(Parser, Debug)]
#[command(name = "plant", version, about)]
struct Args {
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
    match plant::run_with(&args.domain, args.transport) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant: error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
