//! The command-line arguments every process of a run takes to join it: its domain. Flattened into
//! the `plant` and `agent` argument parsers.

use crate::ids::Domain;

/// `--domain NAME`.
#[derive(Debug, Clone, clap::Args)]
pub struct JoinArgs {
    /// The run's domain (its iceoryx2 prefix): 1 to 32 of A-Z a-z 0-9 _ -.
    #[arg(long, default_value = crate::ipc::DEFAULT_DOMAIN)]
    pub domain: Domain,
}

/// Quiets iceoryx2's own logging to errors, as every binary of the project does.
pub fn quiet_iceoryx2() {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
}
