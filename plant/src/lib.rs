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

pub mod bus;
pub mod cycle;
pub mod models;
pub mod sensors;
#[cfg(any(test, feature = "testing"))]
pub mod testing;
pub mod world;

use ipc::{self, Domain, EventKind, IpcError, IpcNode, JOIN_TIMEOUT};
use messages::launch_to_all::RunConfig;
use std::time::Duration;

/// Why the plant stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: Domain, waited: Duration },
    #[error("a plant is already running in domain `{domain}` ({holder}); two plants must never answer one run's ticks")]
    Duplicate { domain: Domain, holder: ipc::LockHolder },
    /// The run asks for a plant model this build does not have.
    #[error(transparent)]
    Model(#[from] messages::convert::UnknownPlantModel),
    /// The run's external plant model failed: no reply in time, a refused one, its link broke.
    #[error(transparent)]
    ModelStep(#[from] models::ModelFault),
    /// The run asks for the external plant model, and this plant has no link to a model program.
    #[error("the run's plant model is external, and this plant has no link to a model program")]
    NoModelLink,
    /// The run asks for a sensor model this build does not have.
    #[error(transparent)]
    Sensor(#[from] messages::convert::UnknownSensorModel),
    /// A transport other than iceoryx2 (another implementation of [`PlantBus`]) failed.
    #[error("{transport} transport: cannot {what}: {source}")]
    Bus {
        transport: &'static str,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
}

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
    if matches!(ran, Err(PlantError::NoRun { .. })) {
        ipc::release_domain_if_unused(domain);
        // Told to stop before a run appeared (its launcher gave up at the start): not an error
        // of ours, and no "no run is live" line that would mislead.
        if ipc::termination_requested() {
            return Ok(());
        }
    }
    drop(lock);
    ran
}

fn serve(domain: &Domain) -> Result<(), PlantError> {
    let (node, config) = join(domain)?;
    let bus = bus::IoxPlantBus::new(&node, domain, &config)?;
    cycle::Cycle::new(bus, &config)?.run()
}
