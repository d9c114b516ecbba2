//! Why the plant stopped with an error: [`PlantError`], at the bottom of the plant's modules.

use ipc::{Domain, IpcError};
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
    ModelStep(#[from] crate::models::ModelFault),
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
