//! One conformance suite for every transport of the cycle, as iceoryx2's own conformance tests run
//! one suite per concept: the same cases ([`cases`]) over every implementation of
//! [`plant::bus::PlantBus`] and [`agents::AgentBus`] (iceoryx2 with socket and with futex events,
//! the socket `baseline` and `floor`, the futex board, the in-memory [`plant::testing::MemNet`]).
//!
//! Each case runs the system's own loops in one process: the plant's [`plant::cycle::Cycle`] on
//! one thread, each agent's [`agents::serve`] on its own, the launcher's part on the test's
//! thread, over a [`BusPair`]: a factory that gives the ends of one transport, connected, in a
//! place of their own (an iceoryx2 domain, a socket folder, a futex board, of unique name). The
//! agents misbehave through a wrapper of their bus (silent, late, dead, NaN, impostor), so that
//! every transport carries the same faults. After each case the place is removed and the removal
//! checked.
//!
//! A new transport is one [`BusPair`] in [`pairs`] and one line in the `conformance!` list below.
//!
//! Nothing here depends on the machine's speed beyond generous bounds: lockstep where it can, and
//! a realtime window of [`cases::REALTIME_WINDOW`] (1 s) where the case is about deadlines; the
//! assertions are on what the frames and the ends recorded.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod cases;
mod harness;
mod pairs;

use agents::AgentBus;
use messages::RobotId;
use messages::launch_to_all::RunConfig;
use messages::launch_to_plant::Tick;
use messages::plant_to_launch::Frame;
use plant::bus::PlantBus;
use std::time::Duration;

/// The launcher's end of a transport: ticks out, frames in.
pub trait LauncherEnd {
    fn send_tick(&mut self, tick: Tick);
    /// The frame of tick `k`, waiting up to `limit`; frames of other ticks are dropped.
    fn await_frame(&mut self, k: u64, limit: Duration) -> Option<Frame>;
}

/// Builds the connected ends of one transport in one process, in a place (domain, folder, board)
/// of its own.
pub trait BusPair: Send + Sync + Sized + 'static {
    /// Short, for the place's name.
    const NAME: &'static str;
    type Launcher: LauncherEnd;
    type Plant: PlantBus;
    type Agent: AgentBus;
    /// A new place named `name` (unique, at most 32 of `A-Z a-z 0-9 _ -`) for a run of `config`;
    /// nothing opened yet.
    fn new(name: &str, config: &RunConfig) -> Self;
    /// The launcher's end (on the test's thread, after the plant's thread has started).
    fn launcher(&self) -> Self::Launcher;
    /// The plant's end (on the plant's thread).
    fn plant(&self) -> Self::Plant;
    /// Robot `robot`'s agent end (on that agent's thread).
    fn agent(&self, robot: RobotId) -> Self::Agent;
    /// Once every end is dropped: what the ends should have removed themselves and did not.
    fn stale(&self) -> Vec<String>;
    /// Removes the place and everything in it.
    fn clean_up(&self);
    /// After [`clean_up`](Self::clean_up): whatever of the place is still there.
    fn remains(&self) -> Vec<String>;
}

/// Every case of [`cases`] over each transport: `module: BusPair type`, one line each.
macro_rules! conformance {
    ($($transport:ident: $pair:ty),* $(,)?) => {$(
        mod $transport {
            use super::cases;
            type Pair = $pair;

            #[test]
            fn a_round_trip_of_one_tick() {
                cases::round_trip::<Pair>();
            }

            #[test]
            fn a_missing_command_is_held_then_stopped() {
                cases::missing_command::<Pair>();
            }

            #[test]
            fn a_late_command_is_dropped_and_counted() {
                cases::late_command::<Pair>();
            }

            #[test]
            fn lockstep_does_not_wait_for_a_dead_agent() {
                cases::dead_agent_in_lockstep::<Pair>();
            }

            #[test]
            fn realtime_holds_then_stops_a_dead_agent() {
                cases::dead_agent_in_realtime::<Pair>();
            }

            #[test]
            fn the_stop_ends_the_plant_and_every_agent() {
                cases::stop::<Pair>();
            }

            #[test]
            fn nan_and_impostor_commands_are_rejected() {
                cases::nan_and_impostor::<Pair>();
            }
        }
    )*};
}

conformance! {
    iceoryx2: super::pairs::Iceoryx2<false>,
    iceoryx2_futex: super::pairs::Iceoryx2<true>,
    baseline: super::pairs::Baseline,
    floor: super::pairs::Floor,
    futex: super::pairs::Futex,
    in_memory: super::pairs::InMemory,
}
