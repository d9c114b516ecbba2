//! The agent: robot i's controller as its own process, for any control law. A law implements
//! [`Controller`] (a pure struct: one sensing sample and the run's parameters in, wheel speeds
//! out); [`run`] gives it the agent's whole life over iceoryx2 (join, lock, blackboard, stop,
//! pauses, fault flags), and [`main`] is a user's `main` with our command line. The `agent`
//! binary is the paper's law, [`PaperLaw`], over it. [`serve`] is the loop over any [`AgentBus`].
//!
//! A law of one's own, start to finish (`examples/rust-agent/` is a whole one):
//!
//! ```no_run
//! use agents::Controller;
//! use messages::WheelSpeeds;
//! use messages::launch_to_all::RunConfig;
//! use messages::plant_to_agent::Sensing;
//!
//! struct Creep;
//! impl Controller for Creep {
//!     fn command(&mut self, _s: &Sensing, config: &RunConfig) -> WheelSpeeds {
//!         WheelSpeeds::new(0.1 * config.max_wheel_speed_mps, 0.1 * config.max_wheel_speed_mps)
//!     }
//! }
//!
//! fn main() -> std::process::ExitCode {
//!     agents::main(|_config| Creep)
//! }
//! ```
//!
//! A law is tested without a process: a sample from `Sensing`'s builders (or
//! [`RunConfig::ideal_sensing`](messages::launch_to_all::RunConfig::ideal_sensing)) and the
//! paper's configuration from [`RunConfig::paper`](messages::launch_to_all::RunConfig::paper),
//! changed where the test needs it; `launch::offline::samples::Samples` feeds it a recorded
//! run tick by tick (`examples/rust-agent/tests/`).
//!
//! ```
//! use agents::{Controller, PaperLaw};
//! use messages::Pose;
//! use messages::launch_to_all::RunConfig;
//! use messages::plant_to_agent::Sensing;
//!
//! let config = RunConfig::paper();
//! let mut law = PaperLaw::from_config(&config);
//! let s = Sensing::of_robot(2)
//!     .with_pose(Pose::new(5.0, 0.0, std::f64::consts::FRAC_PI_2))
//!     .with_neighbour(1, [-5.0, -0.1655], 1.0)
//!     .with_neighbour(3, [-2.8, 5.1345], 2.0);
//! let w = Controller::command(&mut law, &s, &config);
//! // Far from its slot, the right wheel saturates at v_m.
//! assert_eq!((w.left_mps, w.right_mps), (0.08571529366859276, 0.7));
//!
//! // Standing still (v* = 0) at the desired distance from its one neighbour: no command.
//! let still = config.with_velocity([0.0, 0.0]);
//! let s = Sensing::of_robot(1).with_neighbour(2, [1.0, 0.0], 1.0);
//! let w = Controller::command(&mut PaperLaw::from_config(&still), &s, &still);
//! assert_eq!(w, messages::WheelSpeeds::ZERO);
//! ```

pub mod bus;
pub mod controller;
pub mod error;
pub mod fault;
mod life;
pub mod logging;
pub mod paper;

pub use bus::{AgentBus, IoxAgentBus, Step};
pub use controller::Controller;
pub use error::AgentError;
pub use fault::{Fault, FaultKind};
pub use life::{Joined, join, run, serve};
pub use paper::PaperLaw;

use messages::launch_to_all::RunConfig;

/// `agent --id N [--domain NAME] [--fault KIND --fault-from TICK]`, the command line the
/// launcher gives every agent it starts.
#[derive(Debug, Clone, clap::Parser)]
#[command(name = "agent", version, about = "Robot N's controller: joins the run live in DOMAIN and drives robot N.")]
pub struct AgentArgs {
    /// Robot id (1-based, as in the scenario's `[[robots]]` order; at most
    /// [`messages::MAX_ROBOTS`], checked against the run's robots when it joins).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=messages::MAX_ROBOTS as i64))]
    pub id: u32,
    #[command(flatten)]
    pub join: ipc::cli::JoinArgs,
    /// Fault injection: misbehave from tick --fault-from on: `nan` sends NaN wheel speeds,
    /// `impostor` stamps the commands with the next robot's id. The plant refuses both.
    #[arg(long, value_enum)]
    pub fault: Option<FaultKind>,
    /// The first tick of --fault.
    #[arg(long, default_value_t = 0, requires = "fault")]
    pub fault_from: u64,
    /// The controller's parameters, a JSON object (the launcher passes the scenario's
    /// `[[robots]] params` and `--param ID.KEY=VALUE` so; at most 64 KiB).
    #[arg(long, value_name = "JSON")]
    pub params: Option<String>,
}

/// The longest `--params` an agent reads, bytes.
pub const MAX_PARAMS_BYTES: usize = 64 << 10;

/// Reads `--params` into the controller's own parameter type (serde; put
/// `#[serde(deny_unknown_fields)]` on it so that a misspelt key is refused). Absent: `{}`.
pub fn parse_params<P: serde::de::DeserializeOwned>(json: Option<&str>) -> Result<P, String> {
    let json = json.unwrap_or("{}");
    if json.len() > MAX_PARAMS_BYTES {
        return Err(format!("--params: {} bytes, at most {MAX_PARAMS_BYTES}", json.len()));
    }
    serde_json::from_str(json).map_err(|e| format!("--params {json}: {e}"))
}

/// No parameters: what [`main`] accepts (an empty object, or none).
#[derive(Debug, Clone, Copy, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

/// A whole agent program: parses [`AgentArgs`] from the command line, runs the controller that
/// `make` builds, and says why on stderr when it fails (exit 1; a bad command line exits 2, and so
/// does any `--params` key: this controller takes none; see [`main_with_params`]).
pub fn main<C: Controller>(make: impl FnOnce(&RunConfig) -> C) -> std::process::ExitCode {
    main_with_params(|config, _: NoParams| make(config))
}

/// [`main`] for a controller with parameters `P`, read from `--params` by serde
/// ([`parse_params`]): an unknown key, a missing one without a default, or a value of the wrong
/// type is exit 2 naming it, before the agent joins the run.
///
/// ```no_run
/// #[derive(serde::Deserialize)]
/// #[serde(deny_unknown_fields)]
/// struct Gains { damping: f64 }
/// struct Damped(f64);
/// impl agents::Controller for Damped {
///     fn command(&mut self, _: &messages::plant_to_agent::Sensing, _: &messages::launch_to_all::RunConfig) -> messages::WheelSpeeds {
///         messages::WheelSpeeds::new(self.0, self.0)
///     }
/// }
/// fn main() -> std::process::ExitCode {
///     agents::main_with_params(|_config, p: Gains| Damped(p.damping))
/// }
/// ```
pub fn main_with_params<P: serde::de::DeserializeOwned, C: Controller>(
    make: impl FnOnce(&RunConfig, P) -> C,
) -> std::process::ExitCode {
    use clap::Parser;
    let args = AgentArgs::parse();
    let params: P = match parse_params(args.params.as_deref()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("agent {}: error: {e}", args.id);
            return std::process::ExitCode::from(2);
        }
    };
    let make = move |config: &RunConfig| make(config, params);
    // `log::info!` and friends in the controller reach the run's logs with their level.
    logging::init(log::LevelFilter::Info);
    ipc::catch_termination_and_hangup();
    ipc::cli::quiet_iceoryx2();
    let fault = args.fault.map(|kind| Fault { kind, from_tick: args.fault_from });
    match run(args.id, &args.join.domain, fault, make) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("agent {}: error: {e}", args.id);
            std::process::ExitCode::FAILURE
        }
    }
}
