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
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    match agents::run(args.id, &args.domain) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {}: error: {e}", args.id);
            std::process::ExitCode::FAILURE
        }
    }
}
