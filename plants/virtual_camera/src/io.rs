//! The camera's iceoryx2 ports, with the contract's settings: a subscriber
//! on `joint_state`, a listener on `sample_event` (the arm's plant notifies
//! it after each joint sample: the camera's wake-up) and a publisher on
//! `sensor`. The camera notifies nothing: servod ticks on the arm's event
//! and takes the newest frame.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_types::{JointState, SensorSample, ServiceNames};
use sim_plant::io::{open_event, open_pubsub, qos, IoError};

fn err(what: &'static str, service: &str, e: impl core::fmt::Debug) -> IoError {
    IoError {
        what,
        service: service.to_string(),
        detail: format!("{e:?}"),
    }
}

/// The camera's ports on one namespace.
pub struct CameraIo {
    _node: Node<ipc::Service>,
    joints: Subscriber<ipc::Service, JointState, ()>,
    wake: Listener<ipc::Service>,
    sensor: Publisher<ipc::Service, SensorSample, ()>,
    /// Send or receive errors (the loop goes on).
    pub errors: u64,
}

impl CameraIo {
    pub fn open(namespace: &str) -> Result<Self, IoError> {
        let names = ServiceNames::new(namespace).map_err(|e| err("bad namespace", namespace, e))?;
        let node_name = NodeName::new("servod-virtual-camera")
            .map_err(|e| err("bad node name", "servod-virtual-camera", e))?;
        let node = shm_types::iox2_root::create_named_node(Some(&node_name))
            .map_err(|e| err("cannot create node", namespace, e))?;
        let joints = open_pubsub::<JointState>(&node, &names.joint_state)?
            .subscriber_builder()
            .buffer_size(qos::SUBSCRIBER_MAX_BUFFER_SIZE)
            .create()
            .map_err(|e| err("cannot create subscriber", &names.joint_state, e))?;
        let wake = open_event(&node, &names.sample_event)?
            .listener_builder()
            .create()
            .map_err(|e| err("cannot create listener", &names.sample_event, e))?;
        let sensor = open_pubsub::<SensorSample>(&node, &names.sensor)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| err("cannot create publisher", &names.sensor, e))?;
        Ok(Self {
            _node: node,
            joints,
            wake,
            sensor,
            errors: 0,
        })
    }

    /// Waits up to `timeout` for the arm's `sample_event`, then drains it.
    pub fn wait(&mut self, timeout: core::time::Duration) {
        // SAFETY: the descriptor belongs to the listener, which outlives this call.
        let fd = unsafe { self.wake.file_descriptor().native_handle() };
        if !realtime::clock::wait_readable(fd, timeout) {
            std::thread::sleep(timeout);
        }
        if self.wake.try_wait(|_| {}).is_err() {
            self.errors += 1;
        }
    }

    /// Every joint sample received since the last call, in order.
    pub fn drain_joints(&mut self, mut on_joint: impl FnMut(&JointState)) {
        loop {
            match self.joints.receive() {
                Ok(Some(s)) => on_joint(&s),
                Ok(None) => return,
                Err(_) => {
                    self.errors += 1;
                    return;
                }
            }
        }
    }

    pub fn publish(&mut self, frame: &SensorSample) {
        if self.sensor.send_copy(*frame).is_err() {
            self.errors += 1;
        }
    }
}
