//! iceoryx2 as every part of this crate opens it: the socket-event service type ([`Ipc`]), a
//! domain's configuration ([`config`]) and a checked service name.

use crate::domain::Domain;
use crate::error::{IpcError, iox};
use iceoryx2::prelude::*;

/// The iceoryx2 service type of socket events: shared memory between processes, events over
/// unix datagram sockets (iceoryx2's default). The other kind a run may choose is
/// [`FutexIpc`](crate::futex_service::FutexIpc) (the run's event kind).
pub type Ipc = iceoryx2::service::ipc::Service;

/// The iceoryx2 configuration of a domain: the default one with the domain's prefix.
pub fn config(domain: &Domain) -> Result<Config, IpcError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(domain.prefix().as_bytes()).map_err(iox("use the domain as iceoryx2 prefix"))?;
    Ok(cfg)
}

pub(crate) fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    name.try_into().map_err(iox(format!("use `{name}` as a service name")))
}
