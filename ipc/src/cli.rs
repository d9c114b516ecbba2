//! The command line of the run's processes, the contract between the launcher and what it starts:
//! every process takes its domain ([`JoinArgs`]); an agent takes `--id N` and, ours only,
//! `--fault KIND@TICK` ([`FaultKind`]). Flattened into the `plant` and `agent` argument parsers.

use crate::Domain;

/// `--domain NAME`.
#[derive(Debug, Clone, clap::Args)]
pub struct JoinArgs {
    /// The run's domain (its iceoryx2 prefix): 1 to 32 of A-Z a-z 0-9 _ -.
    #[arg(long, default_value = crate::DEFAULT_DOMAIN)]
    pub domain: Domain,
}

/// Quiets iceoryx2's own logging to errors, as every binary of the project does.
pub fn quiet_iceoryx2() {
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
}

/// What a faulty agent does wrong (`agent --fault KIND@TICK`, `launch --fault ID:KIND@TICK`).
/// Its names are clap's: `nan`, `impostor`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FaultKind {
    /// Wheel speeds NaN.
    Nan,
    /// Commands stamped with the next robot's id (robot N's for the last robot: robot 1's).
    Impostor,
}

impl FaultKind {
    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Nan => "nan",
            Self::Impostor => "impostor",
        }
    }
}

impl std::str::FromStr for FaultKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        <Self as clap::ValueEnum>::from_str(s, false).map_err(|_| {
            let names: Vec<&str> = <Self as clap::ValueEnum>::value_variants().iter().map(|k| k.as_str()).collect();
            format!("`{s}` is not a fault: use {}", names.join(" or "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn fault_names_are_claps() {
        for k in FaultKind::value_variants() {
            assert_eq!(k.to_possible_value().map(|v| v.get_name().to_string()), Some(k.as_str().to_string()));
            assert_eq!(k.as_str().parse::<FaultKind>(), Ok(*k));
        }
        assert_eq!("boom".parse::<FaultKind>(), Err("`boom` is not a fault: use nan or impostor".to_string()));
    }
}
