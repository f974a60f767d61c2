//! The same exchange over a Unix domain socket (`SOCK_STREAM`): the sample
//! side writes one message (joint state + sensor sample bytes, `wire`), the
//! command side reads it whole, answers with the command's bytes.
//!
//! Blocking mode uses blocking reads with a timeout (`SO_RCVTIMEO`); spin
//! mode makes the socket non-blocking and retries reads without sleeping.

use crate::wire::{self, COMMAND_BYTES, SAMPLE_BYTES};
use crate::{Initiator, Responder, Wait};
use anyhow::{anyhow, Context, Result};
use shm_types::{JointState, JointVelocityCommand, SensorSample};
use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::{Duration, Instant};

/// Reads exactly `buf.len()` bytes before `deadline`; `Ok(false)` on timeout
/// before the first byte. A timeout mid-message keeps reading (a message
/// is never split between exchanges).
fn read_message(
    stream: &mut UnixStream,
    buf: &mut [u8],
    deadline: Instant,
    wait: Wait,
) -> Result<bool> {
    let mut got = 0;
    while got < buf.len() {
        if wait == Wait::Block {
            let left = deadline.saturating_duration_since(Instant::now());
            let left = if got > 0 {
                left.max(Duration::from_millis(100))
            } else {
                left
            };
            if left.is_zero() {
                return Ok(false);
            }
            stream.set_read_timeout(Some(left))?;
        }
        match stream.read(&mut buf[got..]) {
            Ok(0) => return Err(anyhow!("the peer closed the socket")),
            Ok(n) => got += n,
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                if got == 0 && Instant::now() >= deadline {
                    return Ok(false);
                }
                if wait == Wait::Spin {
                    core::hint::spin_loop();
                }
            }
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e).context("socket read"),
        }
    }
    Ok(true)
}

fn configure(stream: &UnixStream, wait: Wait) -> Result<()> {
    stream
        .set_nonblocking(wait == Wait::Spin)
        .context("cannot set the socket mode")
}

/// The sample side: listens, accepts the responder.
pub struct UdsInitiator {
    stream: UnixStream,
    wait: Wait,
    out: Box<[u8; SAMPLE_BYTES]>,
    reply: [u8; COMMAND_BYTES],
}

impl UdsInitiator {
    /// Binds `path`; `accept` then waits for the responder.
    pub fn bind(path: &Path) -> Result<UnixListener> {
        let _ = std::fs::remove_file(path);
        let listener =
            UnixListener::bind(path).with_context(|| format!("cannot bind {}", path.display()))?;
        listener.set_nonblocking(true)?;
        Ok(listener)
    }

    /// Accepts the responder's connection within `timeout`.
    pub fn accept(listener: &UnixListener, timeout: Duration, wait: Wait) -> Result<Self> {
        let deadline = Instant::now() + timeout;
        loop {
            match listener.accept() {
                Ok((stream, _)) => {
                    configure(&stream, wait)?;
                    return Ok(Self {
                        stream,
                        wait,
                        out: Box::new([0; SAMPLE_BYTES]),
                        reply: [0; COMMAND_BYTES],
                    });
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock && Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(5))
                }
                Err(e) => return Err(e).context("the responder did not connect"),
            }
        }
    }
}

impl Initiator for UdsInitiator {
    fn peer_connected(&self) -> bool {
        true
    }

    fn send(&mut self, joint: &JointState, sensor: &SensorSample) -> Result<()> {
        wire::encode_sample(joint, sensor, &mut self.out);
        write_all(&mut self.stream, &self.out[..])
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<JointVelocityCommand>> {
        let deadline = Instant::now() + timeout;
        if read_message(&mut self.stream, &mut self.reply, deadline, self.wait)? {
            Ok(Some(wire::decode_command(&self.reply)))
        } else {
            Ok(None)
        }
    }
}

/// Writes everything, retrying when a non-blocking socket is full.
fn write_all(stream: &mut UnixStream, mut bytes: &[u8]) -> Result<()> {
    while !bytes.is_empty() {
        match stream.write(bytes) {
            Ok(0) => return Err(anyhow!("the peer closed the socket")),
            Ok(n) => bytes = &bytes[n..],
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                core::hint::spin_loop()
            }
            Err(e) => return Err(e).context("socket write"),
        }
    }
    Ok(())
}

/// The command side: connects to the initiator's socket.
pub struct UdsResponder {
    stream: UnixStream,
    wait: Wait,
    input: Box<[u8; SAMPLE_BYTES]>,
    out: [u8; COMMAND_BYTES],
}

impl UdsResponder {
    pub fn connect(path: &Path, timeout: Duration, wait: Wait) -> Result<Self> {
        let deadline = Instant::now() + timeout;
        let stream = loop {
            match UnixStream::connect(path) {
                Ok(s) => break s,
                Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
                Err(e) => {
                    return Err(e).with_context(|| format!("cannot connect to {}", path.display()))
                }
            }
        };
        configure(&stream, wait)?;
        Ok(Self {
            stream,
            wait,
            input: Box::new([0; SAMPLE_BYTES]),
            out: [0; COMMAND_BYTES],
        })
    }
}

impl Responder for UdsResponder {
    fn receive(&mut self, timeout: Duration) -> Result<Option<(JointState, SensorSample)>> {
        let deadline = Instant::now() + timeout;
        if read_message(&mut self.stream, &mut self.input[..], deadline, self.wait)? {
            Ok(Some(wire::decode_sample(&self.input)))
        } else {
            Ok(None)
        }
    }

    fn send(&mut self, command: &JointVelocityCommand) -> Result<()> {
        wire::encode_command(command, &mut self.out);
        write_all(&mut self.stream, &self.out)
    }
}
