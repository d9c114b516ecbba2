//! What a wait ended with ([`Wake`]), given the process's termination request: whatever woke
//! it, a wait reports [`Wake::Terminate`] once SIGINT, SIGTERM or SIGHUP came.

use crate::termination::termination_requested;

/// What a wait ended with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// A notification arrived, the timeout passed, or a signal other than a termination request
    /// interrupted the wait: look for samples.
    Ready,
    /// SIGINT or SIGTERM: shut down.
    Terminate,
}

/// What a wait cut short by a signal means: [`Wake::Terminate`] once SIGINT, SIGTERM or SIGHUP
/// came (the request is kept: a SIGCONT after it changes nothing), else [`Wake::Ready`] (look
/// again, then wait again).
pub fn interrupted() -> Wake {
    if termination_requested() { Wake::Terminate } else { Wake::Ready }
}

/// What an iceoryx2 `Node::wait` ended with, as a [`Wake`]: [`Wake::Terminate`] once termination
/// was requested, whenever it came; any other signal (SIGCONT after a pause) is [`Wake::Ready`].
pub fn node_waited(result: Result<(), iceoryx2::node::NodeWaitFailure>) -> Wake {
    match result {
        Err(iceoryx2::node::NodeWaitFailure::TerminationRequest) => Wake::Terminate,
        _ => interrupted(),
    }
}

/// [`Wake::Terminate`] if termination was requested, whatever `woke` says: a signal that came
/// while the process was not waiting (computing, writing) interrupted no wait, and a wait that
/// returns at once with samples (lockstep) would never look otherwise.
pub(crate) fn unless_terminating(woke: Wake) -> Wake {
    if termination_requested() { Wake::Terminate } else { woke }
}
