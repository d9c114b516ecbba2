//! `plant [--domain NAME]`: the simulator process of the run live in the domain.

use clap::Parser;

/// The simulator: integrates the robots of the run live in DOMAIN and plays their sensor.
#[derive(Parser, Debug)]
#[command(name = "plant", version, about)]
struct Args {
    /// The run's domain (its iceoryx2 prefix).
    #[arg(long, default_value = shared::ipc::DEFAULT_DOMAIN)]
    domain: String,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    match plant::run(&args.domain) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant: error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
