//! The plant: simulates the robots and plays the sensor. Each tick it sends every agent its
//! sensing sample, collects their commands (until the tick's deadline in realtime mode, until all
//! live agents' are in in lockstep mode), integrates eq. (25) exactly over the period and reports
//! the frame. [`cycle::Cycle`] is that loop over any [`bus::PlantBus`]; [`run`] runs it over
//! iceoryx2.
//!
//! ```
//! use messages::WheelSpeeds;
//! use messages::launch_to_all::RunConfig;
//! use plant::world::World;
//!
//! // The paper's three robots, without processes: sense, then step one tick with robot 1 driving
//! // straight at 0.2 m/s and robots 2 and 3 silent (held, as the watchdog holds a late command).
//! let config = RunConfig::paper();
//! let mut world = World::new(&config).unwrap();
//! assert_eq!(world.sensing(2, 0, 0.0).neighbour_count, 2);
//! let frame = world.step(0, 0.0, &[Some(WheelSpeeds::new(0.2, 0.2)), None, None]).unwrap();
//! assert_eq!(frame.robots[0].applied, WheelSpeeds::new(0.2, 0.2));
//! let moved = world.sensing(1, 1, config.dt_s()).pose;
//! assert!((moved.x_m - 0.2 * config.dt_s()).abs() < 1e-12, "{moved:?}");
//! ```

pub mod error;
pub mod bus;
pub mod cycle;
pub mod models;
pub mod sensors;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod world;

pub use error::PlantError;

use ipc::{self, Domain, EventKind, IpcNode, JOIN_TIMEOUT};
use messages::launch_to_all::RunConfig;

/// The plant's node in `domain`, of the run's event kind (the plant speaks both), and the run's
/// configuration, read from the launcher's blackboard (waiting up to [`JOIN_TIMEOUT`] for a run
/// to appear).
pub fn join(domain: &Domain) -> Result<(IpcNode, RunConfig), PlantError> {
    ipc::join(domain, "plant", JOIN_TIMEOUT, &EventKind::ALL, "")?
        .ok_or_else(|| PlantError::NoRun { domain: domain.clone(), waited: JOIN_TIMEOUT })
}

/// Runs the plant of the run in `domain` until the launcher stops it, disappears, or SIGINT/SIGTERM.
/// A second plant in the domain is refused at once, before it opens anything of the run.
pub fn run(domain: &Domain) -> Result<(), PlantError> {
    // Under `--rt-priority`: no page fault on a tick (the launcher says it once if this fails).
    let _ = ipc::realtime::lock_memory_if_fifo();
    let lock = ipc::lock_role(domain, ipc::UniqueRole::Plant)?
        .map_err(|holder| PlantError::Duplicate { domain: domain.clone(), holder })?;
    let ran = serve(domain);
    // Every iceoryx2 object of ours is gone: a plant that found no run leaves nothing behind.
    if matches!(ran, Err(PlantError::NoRun { .. })) && ipc::leave_without_a_run(domain) {
        return Ok(());
    }
    drop(lock);
    ran
}

fn serve(domain: &Domain) -> Result<(), PlantError> {
    let (node, config) = join(domain)?;
    let bus = bus::IoxPlantBus::new(&node, domain, &config)?;
    cycle::Cycle::new(bus, &config)?.run()
}
