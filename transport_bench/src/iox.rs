//! The exchange over iceoryx2, as servod and viper-sim do it: the sample
//! side publishes a `JointState` and a `SensorSample` and notifies an event
//! service; the command side waits for the event (or polls), takes both,
//! publishes a `JointVelocityCommand` and notifies back.
//!
//! Blocking waits `ppoll` the listener's descriptor (as viper-sim does:
//! `Listener::timed_wait` sleeps in coarse steps on this machine); spinning
//! polls the subscriber without sleeping.

use crate::{Initiator, Responder, Wait};
use anyhow::{anyhow, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;
use shm_types::{JointState, JointVelocityCommand, SensorSample};
use std::time::{Duration, Instant};

type Ipc = ipc::Service;

/// Service names of one exchange, under `prefix`.
struct Names {
    joint: ServiceName,
    sensor: ServiceName,
    command: ServiceName,
    sample_event: ServiceName,
    command_event: ServiceName,
}

impl Names {
    fn new(prefix: &str) -> Result<Self> {
        let n = |s: &str| {
            ServiceName::new(&format!("{prefix}/{s}")).map_err(|e| anyhow!("service name: {e:?}"))
        };
        Ok(Self {
            joint: n("joint_state")?,
            sensor: n("sensor")?,
            command: n("joint_velocity")?,
            sample_event: n("sample_event")?,
            command_event: n("command_event")?,
        })
    }
}

fn node() -> Result<Node<Ipc>> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| anyhow!("cannot create an iceoryx2 node: {e:?}"))
}

fn pubsub<T: core::fmt::Debug + ZeroCopySend>(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> Result<PortFactory<Ipc, T, ()>> {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .open_or_create()
        .map_err(|e| anyhow!("cannot open {name}: {e:?}"))
}

fn publisher<T: core::fmt::Debug + ZeroCopySend>(
    f: &PortFactory<Ipc, T, ()>,
) -> Result<Publisher<Ipc, T, ()>> {
    f.publisher_builder()
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| anyhow!("cannot create a publisher: {e:?}"))
}

fn subscriber<T: core::fmt::Debug + ZeroCopySend>(
    f: &PortFactory<Ipc, T, ()>,
) -> Result<Subscriber<Ipc, T, ()>> {
    f.subscriber_builder()
        .create()
        .map_err(|e| anyhow!("cannot create a subscriber: {e:?}"))
}

fn notifier(node: &Node<Ipc>, name: &ServiceName) -> Result<Notifier<Ipc>> {
    node.service_builder(name)
        .event()
        .open_or_create()
        .map_err(|e| anyhow!("cannot open {name}: {e:?}"))?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("cannot create a notifier: {e:?}"))
}

fn listener(node: &Node<Ipc>, name: &ServiceName) -> Result<Listener<Ipc>> {
    node.service_builder(name)
        .event()
        .open_or_create()
        .map_err(|e| anyhow!("cannot open {name}: {e:?}"))?
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("cannot create a listener: {e:?}"))
}

/// Waits on the listener's descriptor up to `timeout`, then drains it.
fn wait_event(listener: &Listener<Ipc>, timeout: Duration) -> Result<()> {
    // SAFETY: the descriptor belongs to the listener, which outlives this call.
    let fd = unsafe { listener.file_descriptor().native_handle() };
    realtime::clock::wait_readable(fd, timeout);
    listener
        .try_wait(|_| {})
        .map(|_| ())
        .map_err(|e| anyhow!("listener: {e:?}"))
}

/// The sample side (the plant's role).
pub struct IoxInitiator {
    _node: Node<Ipc>,
    command_service: PortFactory<Ipc, JointVelocityCommand, ()>,
    joint_service: PortFactory<Ipc, JointState, ()>,
    joint: Publisher<Ipc, JointState, ()>,
    sensor: Publisher<Ipc, SensorSample, ()>,
    command: Subscriber<Ipc, JointVelocityCommand, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    wait: Wait,
}

impl IoxInitiator {
    pub fn new(prefix: &str, wait: Wait) -> Result<Self> {
        let names = Names::new(prefix)?;
        let node = node()?;
        let joint_service = pubsub::<JointState>(&node, &names.joint)?;
        let sensor_service = pubsub::<SensorSample>(&node, &names.sensor)?;
        let command_service = pubsub::<JointVelocityCommand>(&node, &names.command)?;
        Ok(Self {
            joint: publisher(&joint_service)?,
            sensor: publisher(&sensor_service)?,
            command: subscriber(&command_service)?,
            notifier: notifier(&node, &names.sample_event)?,
            listener: listener(&node, &names.command_event)?,
            command_service,
            joint_service,
            _node: node,
            wait,
        })
    }
}

impl Initiator for IoxInitiator {
    fn peer_connected(&self) -> bool {
        self.command_service.dynamic_config().number_of_publishers() > 0
            && self.joint_service.dynamic_config().number_of_subscribers() > 0
    }

    fn send(&mut self, joint: &JointState, sensor: &SensorSample) -> Result<()> {
        self.joint
            .send_copy(*joint)
            .map_err(|e| anyhow!("send joint: {e:?}"))?;
        self.sensor
            .send_copy(*sensor)
            .map_err(|e| anyhow!("send sensor: {e:?}"))?;
        self.notifier
            .notify()
            .map_err(|e| anyhow!("notify: {e:?}"))?;
        Ok(())
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<JointVelocityCommand>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(c) = self
                .command
                .receive()
                .map_err(|e| anyhow!("receive command: {e:?}"))?
            {
                return Ok(Some(*c));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            match self.wait {
                Wait::Block => wait_event(&self.listener, deadline - now)?,
                Wait::Spin => core::hint::spin_loop(),
            }
        }
    }
}

/// The command side (the daemon's role).
pub struct IoxResponder {
    _node: Node<Ipc>,
    joint: Subscriber<Ipc, JointState, ()>,
    sensor: Subscriber<Ipc, SensorSample, ()>,
    command: Publisher<Ipc, JointVelocityCommand, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    latest_joint: Option<JointState>,
    latest_sensor: Option<SensorSample>,
    wait: Wait,
}

impl IoxResponder {
    pub fn new(prefix: &str, wait: Wait) -> Result<Self> {
        let names = Names::new(prefix)?;
        let node = node()?;
        let joint_service = pubsub::<JointState>(&node, &names.joint)?;
        let sensor_service = pubsub::<SensorSample>(&node, &names.sensor)?;
        let command_service = pubsub::<JointVelocityCommand>(&node, &names.command)?;
        Ok(Self {
            joint: subscriber(&joint_service)?,
            sensor: subscriber(&sensor_service)?,
            command: publisher(&command_service)?,
            notifier: notifier(&node, &names.command_event)?,
            listener: listener(&node, &names.sample_event)?,
            _node: node,
            latest_joint: None,
            latest_sensor: None,
            wait,
        })
    }

    fn drain(&mut self) -> Result<()> {
        while let Some(j) = self.joint.receive().map_err(|e| anyhow!("{e:?}"))? {
            self.latest_joint = Some(*j);
        }
        while let Some(s) = self.sensor.receive().map_err(|e| anyhow!("{e:?}"))? {
            self.latest_sensor = Some(*s);
        }
        Ok(())
    }
}

impl Responder for IoxResponder {
    fn receive(&mut self, timeout: Duration) -> Result<Option<(JointState, SensorSample)>> {
        let deadline = Instant::now() + timeout;
        loop {
            self.drain()?;
            if let (Some(j), Some(s)) = (self.latest_joint, self.latest_sensor) {
                if s.joint_seq == j.seq {
                    self.latest_joint = None;
                    self.latest_sensor = None;
                    return Ok(Some((j, s)));
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            match self.wait {
                Wait::Block => wait_event(&self.listener, deadline - now)?,
                Wait::Spin => core::hint::spin_loop(),
            }
        }
    }

    fn send(&mut self, command: &JointVelocityCommand) -> Result<()> {
        self.command
            .send_copy(*command)
            .map_err(|e| anyhow!("send command: {e:?}"))?;
        self.notifier
            .notify()
            .map_err(|e| anyhow!("notify: {e:?}"))?;
        Ok(())
    }
}
