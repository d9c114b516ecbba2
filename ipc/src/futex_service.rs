//! iceoryx2's inter-process service type with one change: events are futex words in shared memory
//! ([`crate::futex_event::FutexShmCountingBitSet`]) instead of unix datagram sockets. A notify is
//! an atomic exchange (plus a `FUTEX_WAKE` only when the listener sleeps), a timed wait one
//! `FUTEX_WAIT_BITSET` to an absolute deadline: no socket, no polling. Everything else is
//! `iceoryx2::service::ipc::Service`'s: the same shared memory, zero-copy publish-subscribe, node
//! registry and liveness, blackboard.
//!
//! Its listeners have no file descriptor, so they cannot be attached to a WaitSet (a compile-time
//! error); a process that waits on several sources at once (the bridge) speaks only socket events.
//! A process of the other service type cannot notify or hear these listeners: the storage of a
//! listener is named after its type, so a socket notifier does not find a futex listener and vice
//! versa (the run says which kind it uses on its blackboard).

use core::fmt::Debug;
use iceoryx2::service::internal::ServiceInternal;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;

/// The inter-process service type with futex events.
#[derive(Debug, Clone)]
pub struct FutexIpc {}

impl iceoryx2::service::Service for FutexIpc {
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
    type Event = crate::futex_event::FutexShmCountingBitSet;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl ServiceInternal<FutexIpc> for FutexIpc {}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::*;
    use std::time::{Duration, Instant};

    /// A configuration with a prefix of its own, so that the test meets no other.
    fn config(tag: &str) -> Config {
        let mut cfg = Config::default();
        cfg.global.prefix = FileName::new(format!("iox2_fxs_{tag}_{}.", std::process::id()).as_bytes()).unwrap();
        cfg
    }

    /// The files of `prefix` left, but iceoryx2's `…global_mgmt` (kept per prefix even after a
    /// clean exit; removed here).
    fn files_with(prefix: &str) -> Vec<String> {
        let root = Config::default().global.root_path().to_string();
        let mut found = Vec::new();
        for dir in ["/dev/shm".to_string(), root.clone(), format!("{root}/services"), format!("{root}/nodes")] {
            let Ok(entries) = std::fs::read_dir(&dir) else { continue };
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(prefix) && name.ends_with(".global_mgmt") {
                    let _ = std::fs::remove_file(e.path());
                } else if name.starts_with(prefix) {
                    found.push(format!("{dir}/{name}"));
                }
            }
        }
        found
    }

    /// A node of its own and the round trip's two services (samples of `u64`, and their events),
    /// opened or created: each side of the round trip opens them as another process would.
    fn round_trip_services(
        cfg: &Config,
    ) -> (
        Node<FutexIpc>,
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<FutexIpc, u64, ()>,
        iceoryx2::service::port_factory::event::PortFactory<FutexIpc>,
    ) {
        let node = NodeBuilder::new().config(cfg).create::<FutexIpc>().unwrap();
        let name: ServiceName = "futex/round-trip".try_into().unwrap();
        let data = node
            .service_builder(&name)
            .publish_subscribe::<u64>()
            .subscriber_max_buffer_size(128)
            .open_or_create()
            .unwrap();
        let event = node.service_builder(&name).event().open_or_create().unwrap();
        (node, data, event)
    }

    #[test]
    fn publish_subscribe_and_events_round_trip_over_futex_events() {
        let cfg = config("rt");
        let prefix = cfg.global.prefix.to_string();
        {
            let (_node, data, event) = round_trip_services(&cfg);
            let listener = event.listener_builder().create().unwrap();
            let subscriber = data.subscriber_builder().create().unwrap();

            // Another thread publishes with its own node, as another process would.
            let sender = {
                let cfg = cfg.clone();
                std::thread::spawn(move || {
                    let (_node, data, event) = round_trip_services(&cfg);
                    let publisher = data.publisher_builder().create().unwrap();
                    let notifier = event.notifier_builder().create().unwrap();
                    for k in 0..100u64 {
                        std::thread::sleep(Duration::from_millis(1));
                        publisher.send_copy(k).unwrap();
                        notifier.notify_with_custom_event_id(EventId::new(7)).unwrap();
                    }
                })
            };
            let mut got = Vec::new();
            let start = Instant::now();
            while got.len() < 100 && start.elapsed() < Duration::from_secs(10) {
                let mut ids = Vec::new();
                listener.timed_wait(|a| ids.push(a.id.as_value()), Duration::from_secs(1)).unwrap();
                assert!(ids.iter().all(|id| *id == 7), "{ids:?}");
                while let Some(sample) = subscriber.receive().unwrap() {
                    got.push(*sample);
                }
            }
            sender.join().unwrap();
            assert_eq!(got, (0..100).collect::<Vec<_>>());

            // A timed wait with nothing sent times out on time.
            let start = Instant::now();
            assert_eq!(listener.timed_wait(|_| (), Duration::from_millis(50)).unwrap(), 0);
            let waited = start.elapsed();
            assert!(waited >= Duration::from_millis(50) && waited < Duration::from_millis(200), "{waited:?}");
        }
        // Every port and node gone: nothing of the prefix is left.
        assert_eq!(files_with(&prefix), Vec::<String>::new());
    }

    #[test]
    fn a_socket_process_reads_a_futex_runs_blackboard_but_never_meets_its_listeners() {
        let cfg = config("mix");
        let prefix = cfg.global.prefix.to_string();
        {
            let futex = NodeBuilder::new().config(&cfg).create::<FutexIpc>().unwrap();
            let socket = NodeBuilder::new().config(&cfg).create::<ipc::Service>().unwrap();
            let board_name: ServiceName = "futex/board".try_into().unwrap();
            let _board =
                futex.service_builder(&board_name).blackboard_creator::<u32>().add::<u64>(0, 42).create().unwrap();
            let opened = socket.service_builder(&board_name).blackboard_opener::<u32>().open().unwrap();
            let reader = opened.reader_builder().create().unwrap();
            assert_eq!(*reader.entry::<u64>(&0).unwrap().get(), 42, "the blackboard is the same for both types");

            // A socket notifier on a futex run's event service reaches no listener: its
            // notification is lost (so a run must refuse such a process before, by its kind).
            let event_name: ServiceName = "futex/event".try_into().unwrap();
            let event = futex.service_builder(&event_name).event().open_or_create().unwrap();
            let listener = event.listener_builder().create().unwrap();
            let foreign = socket.service_builder(&event_name).event().open_or_create().unwrap();
            let notifier = foreign.notifier_builder().create().unwrap();
            let _ = notifier.notify();
            assert_eq!(listener.timed_wait(|_| (), Duration::from_millis(20)).unwrap(), 0);
        }
        assert_eq!(files_with(&prefix), Vec::<String>::new());
    }
}
