//! franka-plant's iceoryx2 ports, opened with the contract's settings
//! (`sim_plant::io`'s helpers): a publisher on `joint_state`, a notifier on
//! `sample_event`, a subscriber on `joint_velocity`, a listener on
//! `command_event` and the server of `plant_control`. The camera samples
//! come from another process (the vision front end or
//! `servod-virtual-camera`), which publishes `sensor` itself.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_types::{JointState, JointVelocityCommand, PlantRequest, PlantResponse, ServiceNames};
use sim_plant::io::{open_event, open_plant_control, open_pubsub, qos, IoError};

/// Transport counters (the loop never stops on a transport error).
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct IoCounters {
    pub publish_errors: u64,
    pub notify_errors: u64,
    pub receive_errors: u64,
    pub request_errors: u64,
    pub requests: u64,
}

/// The ports of one namespace.
pub struct ArmIo {
    _node: Node<ipc::Service>,
    joint_pub: Publisher<ipc::Service, JointState, ()>,
    sample_notifier: Notifier<ipc::Service>,
    command_sub: Subscriber<ipc::Service, JointVelocityCommand, ()>,
    command_listener: Listener<ipc::Service>,
    server: Server<ipc::Service, PlantRequest, (), PlantResponse, ()>,
    pub counters: IoCounters,
}

fn err(what: &'static str, service: &str, e: impl core::fmt::Debug) -> IoError {
    IoError {
        what,
        service: service.to_string(),
        detail: format!("{e:?}"),
    }
}

impl ArmIo {
    /// Creates the node and the ports of `namespace`.
    pub fn open(namespace: &str) -> Result<Self, IoError> {
        let names = ServiceNames::new(namespace).map_err(|e| err("bad namespace", namespace, e))?;
        let node_name =
            NodeName::new("franka-plant").map_err(|e| err("bad node name", "franka-plant", e))?;
        let node = shm_types::iox2_root::create_named_node(Some(&node_name))
            .map_err(|e| err("cannot create node", namespace, e))?;
        let joint_pub = open_pubsub::<JointState>(&node, &names.joint_state)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err("cannot create publisher", &names.joint_state, e))?;
        let sample_notifier = open_event(&node, &names.sample_event)?
            .notifier_builder()
            .create()
            .map_err(|e| err("cannot create notifier", &names.sample_event, e))?;
        let command_sub = open_pubsub::<JointVelocityCommand>(&node, &names.joint_velocity)?
            .subscriber_builder()
            .buffer_size(qos::SUBSCRIBER_MAX_BUFFER_SIZE)
            .create()
            .map_err(|e| err("cannot create subscriber", &names.joint_velocity, e))?;
        let command_listener = open_event(&node, &names.command_event)?
            .listener_builder()
            .create()
            .map_err(|e| err("cannot create listener", &names.command_event, e))?;
        let server = open_plant_control(&node, &names.plant_control)?
            .server_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err("cannot create server", &names.plant_control, e))?;
        Ok(Self {
            _node: node,
            joint_pub,
            sample_notifier,
            command_sub,
            command_listener,
            server,
            counters: IoCounters::default(),
        })
    }

    /// Publishes the joint state of this cycle and notifies `sample_event`.
    pub fn publish(&mut self, js: &JointState) {
        if self.joint_pub.send_copy(*js).is_err() {
            self.counters.publish_errors += 1;
        }
        if self.sample_notifier.notify().is_err() {
            self.counters.notify_errors += 1;
        }
    }

    /// Receives every pending command, in arrival order.
    pub fn drain_commands(&mut self, mut on_command: impl FnMut(&JointVelocityCommand)) {
        loop {
            match self.command_sub.receive() {
                Ok(Some(sample)) => on_command(&sample),
                Ok(None) => return,
                Err(_) => {
                    self.counters.receive_errors += 1;
                    return;
                }
            }
        }
    }

    /// Waits until `deadline_ns` (monotonic) for `command_event`, or returns
    /// at once when `until_answered` holds after a drain. Returns true when
    /// it was answered.
    pub fn wait_for_answer(
        &mut self,
        deadline_ns: u64,
        mut until_answered: impl FnMut(&mut Self) -> bool,
    ) -> bool {
        loop {
            if until_answered(self) {
                return true;
            }
            let now = realtime::clock::now_ns();
            if now >= deadline_ns {
                return false;
            }
            // SAFETY: the descriptor belongs to the listener, which outlives this call.
            let fd = unsafe { self.command_listener.file_descriptor().native_handle() };
            let left = core::time::Duration::from_nanos(deadline_ns - now);
            if !realtime::clock::wait_readable(fd, left) {
                return false;
            }
            if self.command_listener.try_wait(|_| {}).is_err() {
                self.counters.receive_errors += 1;
            }
        }
    }

    /// Answers every pending `plant_control` request with `handle`.
    pub fn serve_requests(&mut self, mut handle: impl FnMut(&PlantRequest) -> PlantResponse) {
        loop {
            let active = match self.server.receive() {
                Ok(Some(a)) => a,
                Ok(None) => return,
                Err(_) => {
                    self.counters.request_errors += 1;
                    return;
                }
            };
            self.counters.requests += 1;
            let response = handle(active.payload());
            if active.send_copy(response).is_err() {
                self.counters.request_errors += 1;
            }
        }
    }
}
