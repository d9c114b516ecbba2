//! The run's configuration blackboard: the launcher writes the [`RunConfig`] once; the plant and
//! every agent read it to join a running system knowing only its domain.

use crate::{CONFIG_KEY, Ipc, IpcError, iox, names, service_name};
use iceoryx2::prelude::*;
use messages::MAX_ROBOTS;
use messages::launch_to_all::RunConfig;
use std::time::Duration;

/// The run's configuration blackboard, as the launcher creates it.
pub fn create_config_board(
    node: &Node<Ipc>,
    config: RunConfig,
) -> Result<iceoryx2::service::port_factory::blackboard::PortFactory<Ipc, u32>, IpcError> {
    node.service_builder(&service_name(names::CONFIG)?)
        .blackboard_creator::<u32>()
        .max_readers(4 * MAX_ROBOTS)
        .max_nodes(4 * MAX_ROBOTS)
        .add::<RunConfig>(CONFIG_KEY, config)
        .create()
        .map_err(iox("create the configuration blackboard (is a run already live in this domain?)"))
}

/// Reads the run's configuration from the blackboard, waiting up to `timeout` for a launcher to
/// create it. `None` when no run appeared in time.
pub fn read_config(node: &Node<Ipc>, timeout: Duration) -> Result<Option<RunConfig>, IpcError> {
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
                if let Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) = node.wait(Duration::from_millis(20)) {
                    return Ok(None);
                }
            }
            Err(_) => return Ok(None),
        }
    }
}
