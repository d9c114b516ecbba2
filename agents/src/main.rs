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
    /// Fault injection: misbehave from tick --fault-from on: `nan` sends NaN wheel speeds,
    /// `impostor` stamps the commands with the next robot's id. The plant refuses both.
    #[arg(long, value_enum)]
    fault: Option<agents::FaultKind>,
    /// The first tick of --fault.
    #[arg(long, default_value_t = 0, requires = "fault")]
    fault_from: u64,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    shared::cli::quiet_iceoryx2();
    let fault = args.fault.map(|kind| agents::Fault { kind, from_tick: args.fault_from });
    match agents::run(args.id, &args.join.domain, fault) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {}: error: {e}", args.id);
            std::process::ExitCode::FAILURE
        }
    }
}
