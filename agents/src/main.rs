//! `agent --id N [--domain NAME]`: robot N's controller process, the paper's law.

fn main() -> std::process::ExitCode {
    agents::main(agents::PaperLaw::from_config)
}
