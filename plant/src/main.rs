//! `plant [--domain NAME]`: the simulator process of the run live in the domain.

use clap::Parser;

/// The simulator: integrates the robots of the run live in DOMAIN and plays their sensor.
#[derive(Parser, Debug)]
#[command(name = "plant", version, about)]
struct Args {
    #[command(flatten)]
    join: ipc::cli::JoinArgs,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    ipc::catch_termination_and_hangup();
    ipc::cli::quiet_iceoryx2();
    match plant::run(&args.join.domain) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant: error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
