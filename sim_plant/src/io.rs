//! The plant's iceoryx2 ports: one node; publishers for `joint_state` and
//! `sensor`, a subscriber for `joint_velocity`, a notifier on `sample_event`,
//! a listener on `command_event`, a server on `plant_control`.
//!
//! Every service is opened with `open_or_create` and the settings in [`qos`],
//! so any process may start first; a peer must request settings no larger
//! than these (or open without setting them). Publishers use
//! `BackpressureStrategy::DiscardData`: a slow reader never blocks the plant.

use crate::latency::LatencyHistogram;
use crate::plant::{Outputs, Plant, RequestOutcome};
use core::fmt::Debug;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};
use shm_types::{
    JointState, JointVelocityCommand, PlantRequest, PlantResponse, SensorSample, ServiceNames,
};
use std::time::Duration;

/// Service settings used by the plant. Those the daemon also sets come from
/// `shm_types::services::qos`, so both sides request the same values.
pub mod qos {
    use shm_types::services::qos as shared;

    /// Publish-subscribe (`joint_state`, `sensor`, `joint_velocity`): samples
    /// kept for late joiners.
    pub const HISTORY_SIZE: usize = shared::HISTORY;
    /// Publish-subscribe: largest subscriber buffer (the plant's subscriber uses all of it).
    pub const SUBSCRIBER_MAX_BUFFER_SIZE: usize = shared::STREAM_BUFFER;
    /// Publish-subscribe: publishers per service (the owner plus one spare).
    pub const MAX_PUBLISHERS: usize = shared::MAX_PUBLISHERS;
    /// Publish-subscribe: subscribers per service (daemon, bridge, recorder, tests).
    pub const MAX_SUBSCRIBERS: usize = shared::MAX_SUBSCRIBERS;
    /// Every service: nodes that may open it.
    pub const MAX_NODES: usize = shared::MAX_NODES;
    /// Request-response (`plant_control`): servers (the plant, plus one spare).
    pub const RR_MAX_SERVERS: usize = shared::MAX_SERVERS;
    /// Request-response: clients (servoctl, tests, the daemon).
    pub const RR_MAX_CLIENTS: usize = shared::MAX_CLIENTS;
    /// Request-response: requests in flight per client (iceoryx2 default).
    pub const RR_MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = 4;
    /// Request-response: responses buffered per pending request (iceoryx2 default).
    pub const RR_MAX_RESPONSE_BUFFER_SIZE: usize = 2;
    /// Event services (`sample_event`, `command_event`): notifiers (iceoryx2 default).
    pub const EVENT_MAX_NOTIFIERS: usize = shared::EVENT_MAX_NOTIFIERS;
    /// Event services: listeners (iceoryx2 default).
    pub const EVENT_MAX_LISTENERS: usize = shared::EVENT_MAX_LISTENERS;
}

/// An iceoryx2 set-up or transport failure, with the service it concerns.
#[derive(Debug, thiserror::Error)]
#[error("{what} `{service}`: {detail}")]
pub struct IoError {
    pub what: &'static str,
    pub service: String,
    pub detail: String,
}

impl IoError {
    fn new(what: &'static str, service: &str, e: impl Debug) -> Self {
        Self {
            what,
            service: service.to_string(),
            detail: format!("{e:?}"),
        }
    }
}

/// Quiets iceoryx2's own logging (its "No config file was loaded" warning)
/// unless `IOX2_LOG_LEVEL` is set.
pub fn quiet_iceoryx2_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Logs to stderr at `RUST_LOG`, else at `default_level`, with iceoryx2's
/// own logs quiet (the plants of `plants/` start this way).
pub fn init_logging(default_level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    quiet_iceoryx2_logs();
}

fn service_name(name: &str) -> Result<ServiceName, IoError> {
    ServiceName::new(name).map_err(|e| IoError::new("invalid service name", name, e))
}

/// Opens (or creates) a publish-subscribe service with the [`qos`] settings.
pub fn open_pubsub<T: Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>, IoError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .history_size(qos::HISTORY_SIZE)
        .subscriber_max_buffer_size(qos::SUBSCRIBER_MAX_BUFFER_SIZE)
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .map_err(|e| IoError::new("cannot open publish-subscribe service", name, e))
}

/// Opens (or creates) an event service with the [`qos`] settings.
pub fn open_event(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<event::PortFactory<ipc::Service>, IoError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(qos::EVENT_MAX_NOTIFIERS)
        .max_listeners(qos::EVENT_MAX_LISTENERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .map_err(|e| IoError::new("cannot open event service", name, e))
}

/// The request-response service type of `plant_control`.
pub type PlantControlService =
    request_response::PortFactory<ipc::Service, PlantRequest, (), PlantResponse, ()>;

/// Opens (or creates) the `plant_control` request-response service.
pub fn open_plant_control(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<PlantControlService, IoError> {
    node.service_builder(&service_name(name)?)
        .request_response::<PlantRequest, PlantResponse>()
        .max_servers(qos::RR_MAX_SERVERS)
        .max_clients(qos::RR_MAX_CLIENTS)
        .max_active_requests_per_client(qos::RR_MAX_ACTIVE_REQUESTS_PER_CLIENT)
        .max_response_buffer_size(qos::RR_MAX_RESPONSE_BUFFER_SIZE)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .map_err(|e| IoError::new("cannot open request-response service", name, e))
}

/// Transport counters (the loop never stops on a transport error).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IoCounters {
    pub publish_errors: u64,
    pub receive_errors: u64,
    pub notify_errors: u64,
    pub request_errors: u64,
    pub requests: u64,
    /// Commands received (valid or not).
    pub commands_received: u64,
}

/// The plant's ports, created up front.
pub struct PlantIo {
    node: Node<ipc::Service>,
    names: ServiceNames,
    joint_pub: Publisher<ipc::Service, JointState, ()>,
    sensor_pub: Publisher<ipc::Service, SensorSample, ()>,
    command_sub: Subscriber<ipc::Service, JointVelocityCommand, ()>,
    sample_notifier: Notifier<ipc::Service>,
    command_listener: Listener<ipc::Service>,
    server: Server<ipc::Service, PlantRequest, (), PlantResponse, ()>,
    pub counters: IoCounters,
    /// The rendered camera (`--camera-render`); while set, the plant
    /// publishes no `SensorSample` (servod-vision does, from the frames).
    pub camera: Option<crate::camera::RenderedCamera>,
}

impl PlantIo {
    /// Creates the node and every port of `namespace`.
    pub fn open(namespace: &str) -> Result<Self, IoError> {
        let names = ServiceNames::new(namespace)
            .map_err(|e| IoError::new("bad namespace", namespace, e))?;
        let node_name = NodeName::new("viper-sim")
            .map_err(|e| IoError::new("bad node name", "viper-sim", e))?;
        let node = shm_types::iox2_root::create_named_node(Some(&node_name))
            .map_err(|e| IoError::new("cannot create node", namespace, e))?;
        let joint_pub = open_pubsub::<JointState>(&node, &names.joint_state)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| IoError::new("cannot create publisher", &names.joint_state, e))?;
        let sensor_pub = open_pubsub::<SensorSample>(&node, &names.sensor)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| IoError::new("cannot create publisher", &names.sensor, e))?;
        let command_sub = open_pubsub::<JointVelocityCommand>(&node, &names.joint_velocity)?
            .subscriber_builder()
            .buffer_size(qos::SUBSCRIBER_MAX_BUFFER_SIZE)
            .create()
            .map_err(|e| IoError::new("cannot create subscriber", &names.joint_velocity, e))?;
        let sample_notifier = open_event(&node, &names.sample_event)?
            .notifier_builder()
            .create()
            .map_err(|e| IoError::new("cannot create notifier", &names.sample_event, e))?;
        let command_listener = open_event(&node, &names.command_event)?
            .listener_builder()
            .create()
            .map_err(|e| IoError::new("cannot create listener", &names.command_event, e))?;
        let server = open_plant_control(&node, &names.plant_control)?
            .server_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| IoError::new("cannot create server", &names.plant_control, e))?;
        Ok(Self {
            node,
            names,
            joint_pub,
            sensor_pub,
            command_sub,
            sample_notifier,
            command_listener,
            server,
            counters: IoCounters::default(),
            camera: None,
        })
    }

    pub fn names(&self) -> &ServiceNames {
        &self.names
    }

    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Publishes the samples of one instant and notifies `sample_event`.
    /// The camera sample goes first: a daemon that drains the joint sample
    /// then the camera samples holds every frame sent with it (lockstep
    /// with a camera at its own rate relies on it).
    pub fn publish(&mut self, out: &Outputs) {
        if let Some(s) = out.sensor.filter(|_| self.camera.is_none()) {
            if self.sensor_pub.send_copy(s).is_err() {
                self.counters.publish_errors += 1;
            }
        }
        if let Some(j) = out.joint {
            if self.joint_pub.send_copy(j).is_err() {
                self.counters.publish_errors += 1;
            }
        }
        if self.sample_notifier.notify().is_err() {
            self.counters.notify_errors += 1;
        }
    }

    /// Exposes a frame of the rendered camera at this instant, when one is due.
    pub fn capture(&mut self, plant: &Plant, seq: u64, stamp_ns: u64) {
        if let Some(c) = &mut self.camera {
            c.on_sample(plant, seq, stamp_ns);
        }
    }

    /// Receives every pending command, calling `on_command` for each in order.
    pub fn drain_commands(&mut self, mut on_command: impl FnMut(&JointVelocityCommand)) {
        loop {
            match self.command_sub.receive() {
                Ok(Some(sample)) => {
                    self.counters.commands_received += 1;
                    on_command(&sample);
                }
                Ok(None) => return,
                Err(_) => {
                    self.counters.receive_errors += 1;
                    return;
                }
            }
        }
    }

    /// Answers every pending `plant_control` request (non-blocking); returns
    /// true when one made the current sample outdated.
    pub fn serve_requests(&mut self, plant: &mut Plant) -> bool {
        let mut resample = false;
        loop {
            let active = match self.server.receive() {
                Ok(Some(a)) => a,
                Ok(None) => return resample,
                Err(_) => {
                    self.counters.request_errors += 1;
                    return resample;
                }
            };
            self.counters.requests += 1;
            let RequestOutcome {
                response,
                resample: r,
            } = plant.handle_request(active.payload());
            resample |= r;
            if active.send_copy(response).is_err() {
                self.counters.request_errors += 1;
            }
        }
    }

    /// Waits up to `timeout` for a `command_event` notification, then drains
    /// the notifications. `Listener::timed_wait` sleeps in ~10 ms steps on
    /// this machine, so the wait is a `ppoll` on the listener's socket.
    pub fn wait_for_command_event(&mut self, timeout: Duration) {
        // SAFETY: the descriptor belongs to the listener, which outlives this call.
        let fd = unsafe { self.command_listener.file_descriptor().native_handle() };
        if !realtime::clock::wait_readable(fd, timeout) {
            std::thread::sleep(timeout);
        }
        if self.command_listener.try_wait(|_| {}).is_err() {
            self.counters.receive_errors += 1;
        }
    }
}

/// Records the end-to-end latency of a command: now − the stamp of the joint
/// sample it was computed from (ignored when unstamped or from the future).
pub fn record_latency(hist: &mut LatencyHistogram, cmd: &JointVelocityCommand, now_ns: u64) {
    if cmd.joint_stamp_ns != 0 && cmd.joint_stamp_ns <= now_ns {
        hist.record(now_ns - cmd.joint_stamp_ns);
    }
}
