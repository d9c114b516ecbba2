//! The command line of the run's processes, the contract between the launcher and what it starts:
//! every process takes its domain ([`JoinArgs`]); an agent takes `--id N` and, ours only,
//! `--fault KIND@TICK` ([`FaultKind`]). Flattened into the `plant` and `agent` argument parsers.

use crate::domain::{DEFAULT_DOMAIN, Domain};
use std::path::{Path, PathBuf};

/// `--domain NAME`.
#[derive(Debug, Clone, clap::Args)]
pub struct JoinArgs {
    /// The run's domain (its iceoryx2 prefix): 1 to 32 of A-Z a-z 0-9 _ -.
    #[arg(long, default_value = DEFAULT_DOMAIN)]
    pub domain: Domain,
}

/// Where the project's binaries are: `$FORMATION_BIN_DIR` if set, else the folder of the running
/// binary (cargo puts `launch`, `plant`, `agent`, `bridge` and `bench` in one `target/<profile>/`).
pub fn bin_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("FORMATION_BIN_DIR") {
        return dir.into();
    }
    std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf)).unwrap_or_else(|| PathBuf::from("."))
}

/// The one program word that is not a program: `--agent N=ros2` (or `agent = ["ros2"]`) drives
/// robot N from a ROS 2 node, through `ros2-bridge --id N` from `bin_dir`. (A program named
/// `ros2` is started by its path.)
pub const ROS2_AGENT: &str = "ros2";

/// The program and arguments that start robot `id`'s agent in `domain`: our `agent` from
/// `bin_dir`, our `ros2-bridge` for [`ROS2_AGENT`], or `program` (argv: argv[0] as given, a name
/// without `/` looked up in `PATH`) with `--id ID --domain D` after its own arguments.
pub fn agent_command(program: Option<&[String]>, bin_dir: &Path, id: u32, domain: &str) -> (PathBuf, Vec<String>) {
    let (path, mut args) = match program {
        Some([word]) if word == ROS2_AGENT => (bin_dir.join("ros2-bridge"), Vec::new()),
        Some([first, rest @ ..]) => (PathBuf::from(first), rest.to_vec()),
        _ => (bin_dir.join("agent"), Vec::new()),
    };
    args.extend(["--id".into(), id.to_string(), "--domain".into(), domain.to_string()]);
    (path, args)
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
    fn an_agent_is_ours_or_a_program_with_id_and_domain_after_its_arguments() {
        let (p, a) = agent_command(None, Path::new("/bin"), 2, "d");
        assert_eq!((p, a), (PathBuf::from("/bin/agent"), ["--id", "2", "--domain", "d"].map(String::from).to_vec()));
        let argv = ["python3".to_string(), "x.py".to_string()];
        let (p, a) = agent_command(Some(&argv), Path::new("/bin"), 3, "d");
        assert_eq!(
            (p, a),
            (PathBuf::from("python3"), ["x.py", "--id", "3", "--domain", "d"].map(String::from).to_vec())
        );
        let (p, a) = agent_command(Some(&["ros2".to_string()]), Path::new("/bin"), 2, "d");
        assert_eq!(
            (p, a),
            (PathBuf::from("/bin/ros2-bridge"), ["--id", "2", "--domain", "d"].map(String::from).to_vec())
        );
    }

    #[test]
    fn fault_names_are_claps() {
        for k in FaultKind::value_variants() {
            assert_eq!(k.to_possible_value().map(|v| v.get_name().to_string()), Some(k.as_str().to_string()));
            assert_eq!(k.as_str().parse::<FaultKind>(), Ok(*k));
        }
        assert_eq!("boom".parse::<FaultKind>(), Err("`boom` is not a fault: use nan or impostor".to_string()));
    }
}
