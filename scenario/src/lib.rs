//! The scenario file (TOML): what to run. Parsed with serde (`deny_unknown_fields`), then
//! [`Scenario::validate`] rejects every value the system cannot run, naming the field and value.
//!
//! A missing top-level or `[robot]` key takes the paper's value (Section 4 with ERRATA §4–5):
//! `rate_hz = 20`, `duration_s = 20`, `gain = 0.15`, `velocity = [0.25, 0.25·√3]`,
//! `settle_tolerance = 0.05`, `hold_ticks = 2`, `restart = "on-failure"`, `max_restarts = 10`,
//! `restart_backoff_s = 0.1`, `hang_timeout_s = 2`, `robot.axle_track = 0.331` (Pioneer P3-DX),
//! `robot.lookahead = axle_track / 2`, `robot.max_wheel_speed = 0.7`. `robots` and `edges` are
//! required. `[plant]` and `[sensing]` ([`models`]) default to today's plant: kinematic robots and
//! an ideal world-frame sensor.
//!
//! ```
//! use scenario::Scenario;
//!
//! // The paper's scenario parses, validates, and becomes the run's configuration.
//! let s = Scenario::from_toml_str(scenario::DEFAULT_SCENARIO_TOML, "default").unwrap();
//! s.validate().unwrap();
//! assert_eq!((s.run_config(0).robot_count, s.run_config(0).rate_hz), (3, 20.0));
//!
//! // A bad value is refused naming the field and the value.
//! let bad = scenario::DEFAULT_SCENARIO_TOML.replace("gain = 0.15", "gain = -1.0");
//! let e = Scenario::from_toml_str(&bad, "bad.toml").unwrap().validate().unwrap_err();
//! assert!(e.to_string().contains("gain") && e.to_string().contains("-1"), "{e}");
//! ```

pub mod check;
pub mod cpus;
pub mod credentials;
pub mod error;
mod exact;
pub mod limits;
mod load;
pub mod models;
pub mod name;
pub mod params;
pub mod program;
pub mod seconds;
pub mod spec;
pub mod tls;
mod wire;

pub use check::{COINCIDENT_TOLERANCE_M, COLLINEAR_TOLERANCE, check_backoff, check_hang_timeout, check_restarts};
pub use error::ScenarioError;
pub use models::{PlantModel, PlantSection, RangeBearingSection, SensingModel, SensingSection};
pub use program::agent_program_problem;
pub use spec::{DEFAULT_SCENARIO_TOML, EdgeDef, RestartPolicy, RobotModel, RobotStart, Scenario};
pub use wire::check_run_config;
