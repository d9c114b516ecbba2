//! iceoryx2's inter-process service type with one change: events are POSIX semaphores in shared
//! memory (`iceoryx2_cal::event::SemaphoreShmCountingBitSet`, a futex underneath) instead of the
//! default unix-datagram sockets. A notify is then an atomic bit and a `sem_post` (a futex wake
//! only when someone sleeps), a wait a `sem_timedwait`: no socket, no file descriptor, so such
//! listeners cannot be attached to a WaitSet (the system waits on single listeners,
//! [`crate::listen`]). Everything else is `iceoryx2::service::ipc::Service`'s.
//!
//! **Not the default** (build with `--features shared/semaphore-events` to use it): in 0.10 a
//! semaphore on CLOCK_MONOTONIC waits with a timeout by polling (`AdaptiveWait`: `try_wait`,
//! yields, then short sleeps), not in `sem_timedwait`. Lockstep gains from the spinning (one
//! `launch bench --quick`: iceoryx2 cycle p50 36 µs on one core, 40 µs spread, against 48 and
//! 127 µs with datagram events), but every process that waits between 20 Hz ticks polls: the
//! realtime run took about 5,200 µs of CPU per tick per process (10 % of a core each) against the
//! 250 µs target for all together. Every wait of the system has a timeout (deadlines, liveness),
//! so the blocking `sem_wait` path is no way out.

use core::fmt::Debug;
use iceoryx2::service::internal::ServiceInternal;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

/// The inter-process service type with semaphore events.
#[derive(Debug, Clone)]
pub struct SemaphoreIpc {}

impl iceoryx2::service::Service for SemaphoreIpc {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = event::SemaphoreShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl ServiceInternal<SemaphoreIpc> for SemaphoreIpc {}
