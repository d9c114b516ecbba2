//! Channels: a publish-subscribe service paired with an event service of the same name, with the
//! same settings in every process, so that whoever opens a service first creates it right; the
//! run's four channels (ticks, sensing, commands, frames) and the ends of each.

use crate::{Ipc, IpcError, iox, names, service_name};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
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
const EVENT_PORTS: usize = 4 * MAX_ROBOTS;

/// A publish-subscribe service and its paired event service.
pub struct Channel<T: Debug + ZeroCopySend + 'static> {
    name: String,
    data: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    event: iceoryx2::service::port_factory::event::PortFactory<Ipc>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Channel<T> {
    fn open(node: &Node<Ipc>, name: &str, sizes: Sizes) -> Result<Self, IpcError> {
        Self::open_with_event(node, name, name, sizes)
    }

    /// The publish-subscribe service `name` paired with the event service `event_name`.
    fn open_with_event(node: &Node<Ipc>, name: &str, event_name: &str, sizes: Sizes) -> Result<Self, IpcError> {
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
            .open_or_create()
            .map_err(iox(format!("open event service `{event_name}`")))?;
        Ok(Self { name: name.into(), data, event })
    }

    /// Publishers connected to the service now (all processes).
    pub fn publishers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory;
        self.data.dynamic_config().number_of_publishers()
    }

    /// Subscribers connected to the service now (all processes).
    pub fn subscribers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory;
        self.data.dynamic_config().number_of_subscribers()
    }

    /// A publisher with its notifier.
    pub fn sender(&self) -> Result<Sender<T>, IpcError> {
        let publisher =
            self.data.publisher_builder().create().map_err(iox(format!("create a publisher on `{}`", self.name)))?;
        let notifier =
            self.event.notifier_builder().create().map_err(iox(format!("create a notifier on `{}`", self.name)))?;
        Ok(Sender { name: self.name.clone(), publisher, notifier })
    }

    /// A subscriber without a listener, for a process that hears the channel's notifications on
    /// a listener it already has (the plant: ticks and commands share one event service).
    pub fn inbox(&self) -> Result<Inbox<T>, IpcError> {
        let subscriber =
            self.data.subscriber_builder().create().map_err(iox(format!("create a subscriber on `{}`", self.name)))?;
        Ok(Inbox { name: self.name.clone(), subscriber })
    }

    /// A subscriber with its listener. The listener comes first, so that whoever sees the
    /// subscriber connected may rely on the notification of its first sample being heard.
    pub fn receiver(&self) -> Result<Receiver<T>, IpcError> {
        let listener =
            self.event.listener_builder().create().map_err(iox(format!("create a listener on `{}`", self.name)))?;
        let subscriber =
            self.data.subscriber_builder().create().map_err(iox(format!("create a subscriber on `{}`", self.name)))?;
        Ok(Receiver { name: self.name.clone(), subscriber, listener })
    }
}

/// launch → plant ticks, notified on the command event: the plant waits on one listener for
/// ticks and commands alike.
pub fn tick_channel(node: &Node<Ipc>) -> Result<Channel<Tick>, IpcError> {
    Channel::open_with_event(node, names::TICK, names::COMMAND, TICK_SIZES)
}

pub fn sensing_channel(node: &Node<Ipc>, id: RobotId) -> Result<Channel<Sensing>, IpcError> {
    Channel::open(node, &names::sensing(id), SENSING_SIZES)
}

/// Robot `robot`'s commands (its own service), notified on the one command event.
pub fn command_channel(node: &Node<Ipc>, robot: RobotId) -> Result<Channel<WheelCommand>, IpcError> {
    Channel::open_with_event(node, &names::command(robot), names::COMMAND, COMMAND_SIZES)
}

/// The plant's end of every robot's commands: one subscriber per robot and one listener for the
/// command event they all notify.
pub struct CommandInbox {
    subscribers: Vec<Subscriber<Ipc, WheelCommand, ()>>,
    listener: Listener<Ipc>,
}

impl CommandInbox {
    /// The inbox of the `robots` robots of a run. The listener comes first (see
    /// [`Channel::receiver`]).
    pub fn new(node: &Node<Ipc>, robots: usize) -> Result<Self, IpcError> {
        let channels = RobotId::all(robots).map(|r| command_channel(node, r)).collect::<Result<Vec<_>, _>>()?;
        let mut listener = None;
        let mut subscribers = Vec::with_capacity(robots);
        for c in &channels {
            if listener.is_none() {
                listener = Some(c.event.listener_builder().create().map_err(iox("create the command listener"))?);
            }
            subscribers.push(
                c.data.subscriber_builder().create().map_err(iox(format!("create a subscriber on `{}`", c.name)))?,
            );
        }
        let listener = listener.ok_or_else(|| IpcError::NoRobots)?;
        Ok(Self { subscribers, listener })
    }

    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Consumes the pending notifications, then hands every command to `f` with the robot whose
    /// service it came on.
    pub fn drain(&self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), IpcError> {
        self.listener.try_wait(|_| ()).map_err(iox("take the command notifications"))?;
        self.receive_all(f)
    }

    /// Hands every command to `f` with its robot, leaving the notifications alone (after a wait
    /// on the listener, which took them in).
    pub fn receive_all(&self, f: &mut dyn FnMut(RobotId, WheelCommand)) -> Result<(), IpcError> {
        for (i, s) in self.subscribers.iter().enumerate() {
            while let Some(sample) = s.receive().map_err(iox("receive a command"))? {
                f(RobotId::from_index(i), *sample);
            }
        }
        Ok(())
    }
}

pub fn frame_channel(node: &Node<Ipc>) -> Result<Channel<Frame>, IpcError> {
    Channel::open(node, names::FRAME, FRAME_SIZES)
}

/// Receives samples whose notifications another listener takes in (see [`Channel::inbox`]).
pub struct Inbox<T: Debug + ZeroCopySend + 'static> {
    name: String,
    subscriber: Subscriber<Ipc, T, ()>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// Hands every buffered sample to `f`, oldest first.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        while let Some(sample) = self.subscriber.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))? {
            f(*sample);
        }
        Ok(())
    }
}

/// Publishes samples and wakes the listeners of the channel.
pub struct Sender<T: Debug + ZeroCopySend + 'static> {
    name: String,
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Sender<T> {
    /// Writes `value` into a loaned shared-memory sample, sends it and notifies.
    pub fn send(&self, value: T) -> Result<(), IpcError> {
        // Error texts are built only on failure: this is the hot path of the cycle.
        let sample = self.publisher.loan_uninit().map_err(|e| self.fail("loan", e))?;
        sample.write_payload(value).send().map_err(|e| self.fail("send", e))?;
        self.notifier.notify().map_err(|e| self.fail("notify", e))?;
        Ok(())
    }

    fn fail(&self, what: &str, e: impl std::error::Error + Send + Sync + 'static) -> IpcError {
        IpcError::Iceoryx { what: format!("{what} on `{}`", self.name), source: Box::new(e) }
    }
}

/// Receives samples; its listener is what a [`WaitSet`] waits on.
pub struct Receiver<T: Debug + ZeroCopySend + 'static> {
    name: String,
    subscriber: Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Hands every buffered sample to `f`, oldest first, leaving the notifications alone (after
    /// a wait on the listener, which took them in).
    pub fn receive_all(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        while let Some(sample) = self.subscriber.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))? {
            f(*sample);
        }
        Ok(())
    }

    /// Consumes the pending notifications, then hands every buffered sample to `f`, oldest first.
    pub fn drain(&self, mut f: impl FnMut(T)) -> Result<(), IpcError> {
        self.listener.try_wait(|_| ()).map_err(|e| iox(format!("take the notifications of `{}`", self.name))(e))?;
        while let Some(sample) = self.subscriber.receive().map_err(|e| iox(format!("receive on `{}`", self.name))(e))? {
            f(*sample);
        }
        Ok(())
    }
}
