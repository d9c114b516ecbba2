//! `rust-agent --id N [--domain NAME]`: robot N driven by [`rust_agent::SpacedLaw`].

fn main() -> std::process::ExitCode {
    agents::main(|config| rust_agent::SpacedLaw::new(config, rust_agent::Spacing::default()))
}
