//! Channels: a publish-subscribe service paired with an event service of the same name, with the
//! same settings in every process, so that whoever opens a service first creates it right; the
//! run's four channels (ticks, sensing, commands, frames) and the ends of each. Each is of the
//! event kind of the node that opened it ([`crate::kind`]).

use crate::error::{IpcError, iox};
use crate::futex_service::FutexIpc;
use crate::kind::{ByKind, EventKind, IpcNode, each_kind, map_kind};
use crate::names;
use crate::service::{Ipc, service_name};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
use messages::plant_to_model::{ModelReply, ModelRequest};
use messages::{MAX_ROBOTS, RobotId};
use std::fmt::Debug;

/// Sizes of a channel.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    publishers: usize,
    subscribers: usize,
    buffer: usize,
}

// Room for a restarted process whose predecessor's ports are not yet cleaned up.
const TICK_SIZES: Sizes = Sizes { publishers: 2, subscribers: 4, buffer: 4 };
const SENSING_SIZES: Sizes = Sizes { publishers: 2, subscribers: 4, buffer: 4 };
const COMMAND_SIZES: Sizes = Sizes { publishers: 4, subscribers: 4, buffer: 8 };
const FRAME_SIZES: Sizes = Sizes { publishers: 2, subscribers: 4, buffer: 64 };
/// One request and its reply at a time; room for a model program whose predecessor's ports are
/// not yet cleaned up.
const MODEL_SIZES: Sizes = Sizes { publishers: 2, subscribers: 2, buffer: 4 };
const EVENT_PORTS: usize = 4 * MAX_ROBOTS;
/// The largest event id of the run's event services: every notifier notifies the default id 0.
/// A listener's wait takes in its notifications by swapping every counter of iceoryx2's event
/// state, one locked instruction per id up to this one: with iceoryx2's default of 255 that is 256
/// swaps, about 2 µs, on every wake-up of every process (measured with `perf`: a fifth of the
/// busy time of a lockstep cycle on one core). A process that opens the service without asking
/// (the Python agents) is not refused; one that creates it first gets iceoryx2's default.
const EVENT_ID_MAX: usize = 0;

/// A publisher and its notifier, of one service type.
type PublisherEnds<S, T> = (Publisher<S, T, ()>, Notifier<S>);
/// Every robot's command subscriber, of one service type.
type CommandSubscribers<S> = Vec<Subscriber<S, WheelCommand, ()>>;

/// The two services of a channel, of one service type.
struct Services<S: iceoryx2::service::Service, T: Debug + ZeroCopySend + 'static> {
    data: publish_subscribe::PortFactory<S, T, ()>,
    event: event::PortFactory<S>,
}

impl<S: iceoryx2::service::Service, T: Debug + ZeroCopySend + Copy + 'static> Services<S, T> {
    fn open(node: &Node<S>, name: &str, event_name: &str, sizes: Sizes) -> Result<Self, IpcError> {
        let sn = service_name(name)?;
        let en = service_name(event_name)?;
        let data = node
            .service_builder(&sn)
            .publish_subscribe::<T>()
            .max_publishers(sizes.publishers)
            .max_subscribers(sizes.subscribers)
            .subscriber_max_buffer_size(sizes.buffer)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(iox(format!("open service `{name}`")))?;
        let event = node
            .service_builder(&en)
            .event()
            .max_notifiers(EVENT_PORTS)
            .max_listeners(EVENT_PORTS)
            .event_id_max_value(EVENT_ID_MAX)
            .open_or_create()
            .map_err(iox(format!("open event service `{event_name}`")))?;
        Ok(Self { data, event })
    }

    fn publisher(&self, name: &str) -> Result<PublisherEnds<S, T>, IpcError> {
        let publisher =
            self.data.publisher_builder().create().map_err(iox(format!("create a publisher on `{name}`")))?;
        let notifier = self.event.notifier_builder().create().map_err(iox(format!("create a notifier on `{name}`")))?;
        Ok((publisher, notifier))
    }

    fn subscriber(&self, name: &str) -> Result<Subscriber<S, T, ()>, IpcError> {
        self.data.subscriber_builder().create().map_err(iox(format!("create a subscriber on `{name}`")))
    }

    fn listener(&self, name: &str) -> Result<Listener<S>, IpcError> {
        self.event.listener_builder().create().map_err(iox(format!("create a listener on `{name}`")))
    }
}

/// A publish-subscribe service and its paired event service.
pub struct Channel<T: Debug + ZeroCopySend + 'static> {
    name: String,
    services: ByKind<Services<Ipc, T>, Services<FutexIpc, T>>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Channel<T> {
    fn open(node: &IpcNode, name: &str, sizes: Sizes) -> Result<Self, IpcError> {
        Self::open_with_event(node, name, name, sizes)
    }

    /// The publish-subscribe service `name` paired with the event service `event_name`.
    fn open_with_event(node: &IpcNode, name: &str, event_name: &str, sizes: Sizes) -> Result<Self, IpcError> {
        let services = map_kind!(&node.0, n => Services::open(n, name, event_name, sizes)?);
        Ok(Self { name: name.into(), services })
    }

    /// Publishers connected to the service now (all processes).
    pub fn publishers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory;
        each_kind!(&self.services, s => s.data.dynamic_config().number_of_publishers())
    }

    /// Subscribers connected to the service now (all processes).
    pub fn subscribers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory;
        each_kind!(&self.services, s => s.data.dynamic_config().number_of_subscribers())
    }

    /// A publisher with its notifier.
    pub fn sender(&self) -> Result<Sender<T>, IpcError> {
        Ok(Sender { name: self.name.clone(), ends: map_kind!(&self.services, s => s.publisher(&self.name)?) })
    }

    /// A subscriber without a listener, for a process that hears the channel's notifications on
    /// a listener it already has (the plant: ticks and commands share one event service).
    pub fn inbox(&self) -> Result<Inbox<T>, IpcError> {
        Ok(Inbox { name: self.name.clone(), subscriber: map_kind!(&self.services, s => s.subscriber(&self.name)?) })
    }

    /// A subscriber with its listener. The listener comes first, so that whoever sees the
    /// subscriber connected may rely on the notification of its first sample being heard.
    pub fn receiver(&self) -> Result<Receiver<T>, IpcError> {
        let ends = map_kind!(&self.services, s => (s.listener(&self.name)?, s.subscriber(&self.name)?));
        let (listener, subscriber) = match ends {
            ByKind::Socket((l, s)) => (AnyListener(ByKind::Socket(l)), ByKind::Socket(s)),
            ByKind::Futex((l, s)) => (AnyListener(ByKind::Futex(l)), ByKind::Futex(s)),
        };
        Ok(Receiver { name: self.name.clone(), subscriber, listener })
    }
}

/// launch → plant ticks, notified on the command event: the plant waits on one listener for
/// ticks and commands alike.
pub fn tick_channel(node: &IpcNode) -> Result<Channel<Tick>, IpcError> {
    Channel::open_with_event(node, names::TICK, names::COMMAND, TICK_SIZES)
}

pub fn sensing_channel(node: &IpcNode, id: RobotId) -> Result<Channel<Sensing>, IpcError> {
    Channel::open(node, &names::sensing(id), SENSING_SIZES)
}

/// Robot `robot`'s commands (its own service), notified on the one command event.
pub fn command_channel(node: &IpcNode, robot: RobotId) -> Result<Channel<WheelCommand>, IpcError> {
    Channel::open_with_event(node, &names::command(robot), names::COMMAND, COMMAND_SIZES)
}

pub fn frame_channel(node: &IpcNode) -> Result<Channel<Frame>, IpcError> {
    Channel::open(node, names::FRAME, FRAME_SIZES)
}

/// plant → external plant model: each tick's step request.
pub fn model_request_channel(node: &IpcNode) -> Result<Channel<ModelRequest>, IpcError> {
    Channel::open(node, names::MODEL_REQUEST, MODEL_SIZES)
}

/// external plant model → plant: the step replies.
pub fn model_reply_channel(node: &IpcNode) -> Result<Channel<ModelReply>, IpcError> {
    Channel::open(node, names::MODEL_REPLY, MODEL_SIZES)
}

/// A listener of either event kind: what [`crate::wait_on`] blocks on.
pub struct AnyListener(pub(crate) ByKind<Listener<Ipc>, Listener<FutexIpc>>);

impl AnyListener {
    /// Takes in every pending notification without blocking; `what` names the call in an error.
    pub fn take_pending(&self, what: &str) -> Result<(), IpcError> {
        each_kind!(&self.0, l => l.try_wait(|_| ()).map(|_| ()).map_err(iox(what)))
    }

    /// The listener as iceoryx2's socket-event type, if it is one: what a WaitSet can attach
    /// (with a guard whose life the caller manages; see also [`crate::attach_for_life`]).
    pub fn socket(&self) -> Option<&Listener<Ipc>> {
        match &self.0 {
            ByKind::Socket(l) => Some(l),
            ByKind::Futex(_) => None,
        }
    }

    /// The event kind of the listener.
    pub fn kind(&self) -> EventKind {
        self.0.kind()
    }
}

impl From<Listener<Ipc>> for AnyListener {
    fn from(l: Listener<Ipc>) -> Self {
        Self(ByKind::Socket(l))
    }
}

impl From<Listener<FutexIpc>> for AnyListener {
    fn from(l: Listener<FutexIpc>) -> Self {
        Self(ByKind::Futex(l))
    }
}

/// The plant's end of every robot's commands: one subscriber per robot and one listener for the
/// command event they all notify.
pub struct CommandInbox {
    subscribers: ByKind<CommandSubscribers<Ipc>, CommandSubscribers<FutexIpc>>,
    listener: AnyListener,
}

fn command_ends<S: iceoryx2::service::Service>(
    node: &Node<S>,
    robots: usize,
) -> Result<(Listener<S>, CommandSubscribers<S>), IpcError> {
    let mut listener = None;
    let mut subscribers = Vec::with_capacity(robots);
    for robot in RobotId::all(robots) {
        let name = names::command(robot);
        let services = Services::<S, WheelCommand>::open(node, &name, names::COMMAND, COMMAND_SIZES)?;
        if listener.is_none() {
            listener = Some(services.event.listener_builder().create().map_err(iox("create the command listener"))?);
        }
        subscribers.push(services.subscriber(&name)?);
    }
    Ok((listener.ok_or(IpcError::NoRobots)?, subscribers))
}

impl CommandInbox {
    /// The inbox of the `robots` robots of a run. The listener comes first (see
    /// [`Channel::receiver`]).
    pub fn new(node: &IpcNode, robots: usize) -> Result<Self, IpcError> {
        Ok(match &node.0 {
            ByKind::Socket(n) => {
                let (l, s) = command_ends(n, robots)?;
                Self { subscribers: ByKind::Socket(s), listener: AnyListener(ByKind::Socket(l)) }
            }
            ByKind::Futex(n) => {
                let (l, s) = command_ends(n, robots)?;
                Self { subscribers: ByKind::Futex(s), listener: AnyListener(ByKind::Futex(l)) }
            }
        })
    }

    pub fn listener(&self) -> &AnyListener {
        &self.listener
    }

    /// Consumes the pending notifications, then hands every command to `f` with the robot whose
    /// service it came on.
    pub fn drain(&self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), IpcError> {
        self.listener.take_pending("take the command notifications")?;
        self.receive_all(f)
    }

    /// Hands every command to `f` with its robot, leaving the notifications alone (after a wait
    /// on the listener, which took them in).
    pub fn receive_all(&self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), IpcError> {
        each_kind!(&self.subscribers, subscribers => {
            for (i, s) in subscribers.iter().enumerate() {
                while let Some(sample) = s.receive().map_err(iox("receive a command"))? {
                    f(RobotId::from_index(i), *sample);
                }
            }
        });
        Ok(())
    }
}

/// Receives samples whose notifications another listener takes in (see [`Channel::inbox`]).
pub struct Inbox<T: Debug + ZeroCopySend + 'static> {
    name: String,
    subscriber: ByKind<Subscriber<Ipc, T, ()>, Subscriber<FutexIpc, T, ()>>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// Hands every buffered sample to `f`, oldest first.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        each_kind!(&self.subscriber, s => {
            while let Some(sample) = s.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))? {
                f(*sample);
            }
        });
        Ok(())
    }
}

/// Publishes samples and wakes the listeners of the channel.
pub struct Sender<T: Debug + ZeroCopySend + 'static> {
    name: String,
    ends: ByKind<PublisherEnds<Ipc, T>, PublisherEnds<FutexIpc, T>>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Sender<T> {
    /// Writes `value` into a loaned shared-memory sample, sends it and notifies.
    pub fn send(&self, value: T) -> Result<(), IpcError> {
        // Error texts are built only on failure: this is the hot path of the cycle.
        each_kind!(&self.ends, (publisher, notifier) => {
            let sample = publisher.loan_uninit().map_err(|e| self.fail("loan", e))?;
            sample.write_payload(value).send().map_err(|e| self.fail("send", e))?;
            notifier.notify().map_err(|e| self.fail("notify", e))?;
        });
        Ok(())
    }

    /// As [`send`](Self::send), copying `value` once, straight into the loaned sample: for
    /// large samples (a frame is 13.5 KB), where passing by value costs a copy of its own on
    /// every tick, from a cache that 50 ms of sleep left cold.
    pub fn send_ref(&self, value: &T) -> Result<(), IpcError> {
        each_kind!(&self.ends, (publisher, notifier) => {
            let mut sample = publisher.loan_uninit().map_err(|e| self.fail("loan", e))?;
            sample.payload_mut().write(*value);
            // SAFETY: the payload was written in full on the line above.
            let sample = unsafe { sample.assume_init() };
            sample.send().map_err(|e| self.fail("send", e))?;
            notifier.notify().map_err(|e| self.fail("notify", e))?;
        });
        Ok(())
    }

    fn fail(&self, what: &str, e: impl std::error::Error + Send + Sync + 'static) -> IpcError {
        IpcError::Iceoryx { what: format!("{what} on `{}`", self.name), source: Box::new(e) }
    }
}

/// Receives samples; its listener is what [`crate::wait_on`] (or, for socket events, a WaitSet)
/// waits on.
pub struct Receiver<T: Debug + ZeroCopySend + 'static> {
    name: String,
    subscriber: ByKind<Subscriber<Ipc, T, ()>, Subscriber<FutexIpc, T, ()>>,
    listener: AnyListener,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    pub fn listener(&self) -> &AnyListener {
        &self.listener
    }

    /// Hands every buffered sample to `f`, oldest first, leaving the notifications alone (after
    /// a wait on the listener, which took them in).
    pub fn receive_all(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        each_kind!(&self.subscriber, s => {
            while let Some(sample) = s.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))? {
                f(*sample);
            }
        });
        Ok(())
    }

    /// As [`receive_all`](Self::receive_all), lending each sample where it lies in shared
    /// memory: the caller copies only what it keeps (see [`Sender::send_ref`]).
    pub fn receive_each(&self, mut f: impl FnMut(&T)) -> Result<(), IpcError> {
        self.receive_until(|t| {
            f(t);
            false
        })
    }

    /// As [`receive_each`](Self::receive_each), until `f` returns `true`: the samples after that
    /// one stay buffered for the next receive.
    pub fn receive_until(&self, mut f: impl FnMut(&T) -> bool) -> Result<(), IpcError> {
        each_kind!(&self.subscriber, s => {
            while let Some(sample) = s.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))? {
                if f(&sample) {
                    break;
                }
            }
        });
        Ok(())
    }

    /// Whether a sample is buffered, without taking it.
    pub fn has_samples(&self) -> Result<bool, IpcError> {
        let has = each_kind!(&self.subscriber, s => s.has_samples());
        has.map_err(|e| iox(format!("look for samples on `{}`", self.name))(e))
    }

    /// Consumes the pending notifications, then hands every buffered sample to `f`, oldest first.
    pub fn drain(&self, f: impl FnMut(T)) -> Result<(), IpcError> {
        self.listener.take_pending(&format!("take the notifications of `{}`", self.name))?;
        self.receive_all(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::kind::node;
    use crate::wait::wait_on;
    use crate::wake::Wake;
    use messages::plant_to_launch::Frame;
    use std::time::Duration;

    #[test]
    fn a_frame_sent_by_reference_is_lent_back_whole_and_notified_with_either_kind() {
        for kind in EventKind::ALL {
            let domain = Domain::new(&format!("channel_test_{}_{}", std::process::id(), kind.as_str())).unwrap();
            {
                let n = node(&domain, "launch", kind).unwrap();
                let frames = frame_channel(&n).unwrap();
                let (rx, tx) = (frames.receiver().unwrap(), frames.sender().unwrap());
                // SAFETY: Frame is plain numbers (repr(C)); all zero is a valid value.
                let mut f: Frame = unsafe { std::mem::zeroed() };
                for k in [3u64, 4, 5] {
                    f.tick = k;
                    f.robots[15].pose.theta_rad = k as f64 + 0.25; // the last bytes, too
                    tx.send_ref(&f).unwrap();
                }
                assert_eq!(wait_on(rx.listener(), Duration::from_secs(1)).unwrap(), Wake::Ready);
                let mut seen = Vec::new();
                rx.receive_each(|g| seen.push((g.tick, g.robots[15].pose.theta_rad))).unwrap();
                assert_eq!(seen, [(3, 3.25), (4, 4.25), (5, 5.25)], "{kind:?}");
                let mut again = 0;
                rx.receive_each(|_| again += 1).unwrap();
                assert_eq!(again, 0, "each sample is lent once");
                assert!(!rx.has_samples().unwrap());
                // Received until one: the ones after it stay buffered, for either kind.
                for k in [6u64, 7, 8] {
                    f.tick = k;
                    tx.send_ref(&f).unwrap();
                }
                assert!(rx.has_samples().unwrap(), "{kind:?}");
                let mut upto = Vec::new();
                rx.receive_until(|g| {
                    upto.push(g.tick);
                    g.tick >= 7
                })
                .unwrap();
                assert_eq!(upto, [6, 7], "{kind:?}");
                let mut rest = Vec::new();
                rx.receive_each(|g| rest.push(g.tick)).unwrap();
                assert_eq!(rest, [8], "{kind:?}");
            }
            let _ = crate::registry::remove_domain_files(&domain);
        }
    }
}
