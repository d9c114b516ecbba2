//! The command-line arguments every process of a run takes to join it: its domain and (for the
//! benchmark) its transport. Flattened into the `plant` and `agent` argument parsers.

/// `--domain NAME [--transport T]`.
#[derive(Debug, Clone, clap::Args)]
pub struct JoinArgs {
    /// The run's domain (its iceoryx2 prefix).
    #[arg(long, default_value = crate::ipc::DEFAULT_DOMAIN)]
    pub domain: String,
    /// How the samples of the cycle travel: iceoryx2 (the system), or the benchmark's socket
    /// baselines (baseline: Unix stream sockets with bincode; floor: Unix datagrams, raw bytes).
    #[arg(long, default_value = "iceoryx2", value_parser = clap::value_parser!(crate::sockets::Transport), hide = true)]
    pub transport: crate::sockets::Transport,
}

/// Quiets iceoryx2's own logging to errors, as every binary of the project does.
pub fn quiet_iceoryx2() {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
}
