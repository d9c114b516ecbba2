//! `rust-agent --id N [--domain NAME] [--params JSON]`: robot N driven by [`rust_agent::SpacedLaw`],
//! its [`rust_agent::Spacing`] from `--params`.

fn main() -> std::process::ExitCode {
    agents::main_with_params(|config, spacing: rust_agent::Spacing| rust_agent::SpacedLaw::new(config, spacing))
}
