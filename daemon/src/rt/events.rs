//! The loop's event ports: the plant's `sample_event`, waited on with
//! `ppoll` to an absolute deadline (nothing allocates), and
//! `command_event`, notified after every command.

use anyhow::{Context, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use realtime::clock::{now_ns, wait_readable, WaitStrategy};
use shm_types::services::qos;
use shm_types::ServiceNames;

type Ipc = ipc::Service;

/// The event ports of the loop: the plant's `sample_event` (listened to
/// when locked) and `command_event` (notified after every command, so the
/// plant can apply it on arrival, in every timing mode).
pub struct Events {
    samples: Listener<Ipc>,
    commands: Notifier<Ipc>,
}

fn open_event(
    node: &Node<Ipc>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
    let service: ServiceName = name
        .try_into()
        .with_context(|| format!("service name {name}"))?;
    node.service_builder(&service)
        .event()
        .max_notifiers(qos::EVENT_MAX_NOTIFIERS)
        .max_listeners(qos::EVENT_MAX_LISTENERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .with_context(|| format!("cannot open event service {name}"))
}

impl Events {
    pub fn open(node: &Node<Ipc>, names: &ServiceNames) -> Result<Self> {
        let samples = open_event(node, &names.sample_event)?
            .listener_builder()
            .create()
            .context("sample_event listener")?;
        let commands = open_event(node, &names.command_event)?
            .notifier_builder()
            .create()
            .context("command_event notifier")?;
        Ok(Self { samples, commands })
    }

    /// Tells the plant a command was published (a failure only delays the
    /// command to the plant's next cycle, where it drains its subscriber).
    pub fn command_published(&self) {
        let _ = self.commands.notify();
    }

    /// Waits until the sample event fires or `deadline_ns` passes, then
    /// consumes the notifications. Allocates nothing.
    pub fn wait_sample_event(&self, deadline_ns: u64) {
        let now = now_ns();
        if now < deadline_ns {
            // SAFETY: the descriptor belongs to the listener, which outlives this call.
            let fd = unsafe { self.samples.file_descriptor().native_handle() };
            let left = core::time::Duration::from_nanos(deadline_ns - now);
            if !wait_readable(fd, left) {
                // ppoll failed (should not happen): keep the deadline.
                WaitStrategy::Sleep.wait(deadline_ns);
            }
        }
        let _ = self.samples.try_wait(|_| {});
    }
}
