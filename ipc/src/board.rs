//! The run's configuration blackboard: the launcher writes the [`RunConfig`] once; the plant and
//! every agent read it to join a running system knowing only its domain. The configuration says
//! the run's event kind ([`RunConfig::event_kind`]), so that a process that cannot speak it is
//! refused before it opens a channel (`join`).

use crate::error::{IpcError, iox};
use crate::futex_service::FutexIpc;
use crate::kind::{ByKind, IpcNode, each_kind, map_kind};
use crate::names;
use crate::service::{Ipc, service_name};
use crate::wake::{Wake, node_waited};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::blackboard::PortFactory;
use messages::MAX_ROBOTS;
use messages::launch_to_all::RunConfig;
use std::time::Duration;

/// The blackboard key under which the run's configuration is stored.
pub const CONFIG_KEY: u32 = 0;

/// The run's configuration blackboard, as its creator holds it (the board lives as long as this).
pub struct ConfigBoard(#[allow(dead_code)] ByKind<PortFactory<Ipc, u32>, PortFactory<FutexIpc, u32>>);

fn create_of<S: iceoryx2::service::Service>(
    node: &Node<S>,
    config: RunConfig,
) -> Result<PortFactory<S, u32>, IpcError> {
    node.service_builder(&service_name(names::CONFIG)?)
        .blackboard_creator::<u32>()
        .max_readers(4 * MAX_ROBOTS)
        .max_nodes(4 * MAX_ROBOTS)
        .add::<RunConfig>(CONFIG_KEY, config)
        .create()
        .map_err(iox("create the configuration blackboard (is a run already live in this domain?)"))
}

/// Creates the run's configuration blackboard with `config`, whose event kind is set to the
/// node's (the kind of every channel the node opens).
pub fn create_config_board(node: &IpcNode, config: RunConfig) -> Result<ConfigBoard, IpcError> {
    let config = RunConfig { event_kind: node.kind().code(), ..config };
    Ok(ConfigBoard(map_kind!(&node.0, n => create_of(n, config)?)))
}

fn read_of<S: iceoryx2::service::Service>(node: &Node<S>, timeout: Duration) -> Result<Option<RunConfig>, IpcError> {
    let sn = service_name(names::CONFIG)?;
    let start = std::time::Instant::now();
    loop {
        match node
            .service_builder(&sn)
            .blackboard_opener::<u32>()
            .max_readers(4 * MAX_ROBOTS)
            .max_nodes(4 * MAX_ROBOTS)
            .open()
        {
            Ok(board) => {
                let reader =
                    board.reader_builder().create().map_err(iox("create a reader of the configuration blackboard"))?;
                let entry = reader
                    .entry::<RunConfig>(&CONFIG_KEY)
                    .map_err(iox("read the configuration entry of the blackboard"))?;
                return Ok(Some(*entry.get()));
            }
            Err(_) if start.elapsed() < timeout => {
                if node_waited(node.wait(Duration::from_millis(20))) == Wake::Terminate {
                    return Ok(None);
                }
            }
            Err(_) => return Ok(None),
        }
    }
}

/// Reads the run's configuration from the blackboard, waiting up to `timeout` for a launcher to
/// create it. `None` when no run appeared in time. (To join a run, use `join`, which
/// also checks its event kind.)
pub fn read_config(node: &IpcNode, timeout: Duration) -> Result<Option<RunConfig>, IpcError> {
    each_kind!(&node.0, n => read_of(n, timeout))
}
