//! iceoryx2 ports of the daemon: subscribers for the plant's samples,
//! publishers for commands and telemetry, the control request server.
//! Every service is opened with `open_or_create` and the shared QoS of
//! `shm_types::services::qos`, so processes may start in any order.

use anyhow::{Context, Result};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_types::services::qos;
use shm_types::{
    ControlRequest, ControlResponse, JointState, JointVelocityCommand, SensorSample, ServiceNames,
    Telemetry,
};

type Ipc = ipc::Service;

/// Quiets iceoryx2's own logging unless the user set IOX2_LOG_LEVEL.
pub fn quiet_iceoryx_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Opens (or creates) a 1 kHz publish-subscribe stream.
pub fn stream<T: core::fmt::Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<Ipc>,
    name: &str,
    buffer: usize,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>> {
    let service_name: ServiceName = name
        .try_into()
        .with_context(|| format!("service name {name}"))?;
    node.service_builder(&service_name)
        .publish_subscribe::<T>()
        .history_size(qos::HISTORY)
        .subscriber_max_buffer_size(buffer)
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .with_context(|| format!("cannot open service {name}"))
}

/// The daemon's ports.
pub struct Ports {
    pub node: Node<Ipc>,
    pub joint: Subscriber<Ipc, JointState, ()>,
    pub sensor: Subscriber<Ipc, SensorSample, ()>,
    pub command: Publisher<Ipc, JointVelocityCommand, ()>,
    pub telemetry: Publisher<Ipc, Telemetry, ()>,
    pub server: Server<Ipc, ControlRequest, (), ControlResponse, ()>,
    /// `sample_event` listener and `command_event` notifier.
    pub events: crate::rt::events::Events,
}

impl Ports {
    pub fn open(names: &ServiceNames) -> Result<Self> {
        let node = shm_types::iox2_root::create_node()?;
        let joint = stream::<JointState>(&node, &names.joint_state, qos::STREAM_BUFFER)?
            .subscriber_builder()
            .create()
            .context("joint_state subscriber")?;
        let sensor = stream::<SensorSample>(&node, &names.sensor, qos::STREAM_BUFFER)?
            .subscriber_builder()
            .create()
            .context("sensor subscriber")?;
        let command =
            stream::<JointVelocityCommand>(&node, &names.joint_velocity, qos::STREAM_BUFFER)?
                .publisher_builder()
                .backpressure_strategy(BackpressureStrategy::DiscardData)
                .create()
                .context(
                    "joint_velocity publisher (is another servod running on this namespace?)",
                )?;
        let telemetry = stream::<Telemetry>(&node, &names.telemetry, qos::TELEMETRY_BUFFER)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .context("telemetry publisher")?;
        let control_name: ServiceName =
            names.control.as_str().try_into().context("control name")?;
        let server = node
            .service_builder(&control_name)
            .request_response::<ControlRequest, ControlResponse>()
            .max_clients(qos::MAX_CLIENTS)
            .max_servers(qos::MAX_SERVERS)
            .max_nodes(qos::MAX_NODES)
            .open_or_create()
            .context("cannot open the control service")?
            .server_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .context("control server")?;
        let events = crate::rt::events::Events::open(&node, names)?;
        Ok(Self {
            events,
            node,
            joint,
            sensor,
            command,
            telemetry,
            server,
        })
    }
}

/// Drains a subscriber, keeping the newest sample in `latest`. Returns how
/// many samples arrived. Receive errors count as no sample.
pub fn drain<T: core::fmt::Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<Ipc, T, ()>,
    latest: &mut Option<T>,
) -> u32 {
    let mut n = 0;
    while let Ok(Some(sample)) = sub.receive() {
        *latest = Some(*sample.payload());
        n += 1;
    }
    n
}

/// Publishes a copy of `value`; a failed send is counted by the caller.
pub fn publish<T: core::fmt::Debug + ZeroCopySend + Copy>(
    publisher: &Publisher<Ipc, T, ()>,
    value: &T,
) -> bool {
    match publisher.loan_uninit() {
        Ok(sample) => sample.write_payload(*value).send().is_ok(),
        Err(_) => false,
    }
}
