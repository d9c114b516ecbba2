//! `agent --id N [--domain NAME]`: robot N's controller process.

use clap::Parser;

/// Robot N's controller: joins the run live in DOMAIN and drives robot N.
#[derive(Parser, Debug)]
#[command(name = "agent", version, about)]
struct Args {
    /// Robot id (1-based, as in the scenario's `[[robots]]` order).
    #[arg(long)]
    id: u32,
    #[command(flatten)]
    join: shared::cli::JoinArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    shared::cli::quiet_iceoryx2();
    match agents::run(args.id, &args.join.domain) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {}: error: {e}", args.id);
            std::process::ExitCode::FAILURE
        }
    }
}
