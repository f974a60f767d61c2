//! Bounded request serving: the loop answers at most
//! [`REQUESTS_PER_TICK`] control requests per tick, oldest first, so that a
//! flood of requests costs a bounded slice of each tick instead of the tick.
//!
//! Requests that wait are *parked*: received and held, unanswered, in a
//! FIFO. A parked request stays borrowed from its client's connection, and
//! iceoryx2 lets a client have at most [`ACTIVE_REQUESTS_PER_CLIENT`]
//! requests in flight (the server skips a connection whose requests are all
//! borrowed, and the client's next `send` fails). So a flooding client
//! throttles itself: it holds at most that many places in the queue, and a
//! quiet client's request waits behind at most
//! `MAX_CLIENTS × ACTIVE_REQUESTS_PER_CLIENT` others, i.e. at most
//! [`MAX_PARKED`] / [`REQUESTS_PER_TICK`] ticks (16 ms at 1 kHz).
//!
//! The queue is allocated once; parking a request never allocates.

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::ipc;
use shm_types::services::qos;
use shm_types::{ControlRequest, ControlResponse};
use std::collections::VecDeque;

type Ipc = ipc::Service;
/// One received, unanswered request.
pub type Active = ActiveRequest<Ipc, ControlRequest, (), ControlResponse, ()>;
type ControlServer = Server<Ipc, ControlRequest, (), ControlResponse, ()>;

/// Requests answered per tick at most (the rest wait for the next ticks).
pub const REQUESTS_PER_TICK: usize = 4;

/// Requests one client may have in flight: iceoryx2's default
/// `max_active_requests_per_client`, which the control service keeps.
pub const ACTIVE_REQUESTS_PER_CLIENT: usize = 4;

/// Requests that can be parked at once: every client's in-flight requests.
pub const MAX_PARKED: usize = qos::MAX_CLIENTS * ACTIVE_REQUESTS_PER_CLIENT;

/// The FIFO of parked requests.
pub struct RequestQueue {
    parked: VecDeque<Active>,
}

impl Default for RequestQueue {
    fn default() -> Self {
        Self::new()
    }
}

impl RequestQueue {
    pub fn new() -> Self {
        Self {
            parked: VecDeque::with_capacity(MAX_PARKED),
        }
    }

    /// Parks what arrived, at most up to the queue's capacity (a full queue
    /// leaves the rest in the clients' buffers). Receive errors count as
    /// nothing received.
    pub fn take(&mut self, server: &ControlServer) {
        while self.parked.len() < MAX_PARKED {
            match server.receive() {
                Ok(Some(active)) => self.parked.push_back(active),
                _ => break,
            }
        }
    }

    /// The oldest parked request, to be answered now.
    pub fn pop_oldest(&mut self) -> Option<Active> {
        self.parked.pop_front()
    }

    /// Requests waiting.
    pub fn len(&self) -> usize {
        self.parked.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parked.is_empty()
    }
}
