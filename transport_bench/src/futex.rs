//! The same exchange over a plain shared-memory mailbox woken by a futex:
//! no iceoryx2, no socket — the floor of a cross-process wake-up on this
//! kernel. One file under `/dev/shm` holds the sample slot, the command slot
//! and a sequence word per slot; the writer copies its payload into the slot,
//! bumps the word (release) and `FUTEX_WAKE`s it; the reader waits with
//! `FUTEX_WAIT_BITSET` to an **absolute** CLOCK_MONOTONIC deadline (what
//! servod's locked tick would need), or spins on the word (`--spin`).
//!
//! The exchange is ping-pong, so one slot per direction suffices: a slot is
//! rewritten only after its reader answered (a lost exchange may tear one
//! late copy; the bench then counts it as lost, never as a latency).

use crate::{Initiator, Responder, Wait};
use anyhow::{anyhow, Context, Result};
use shm_types::{JointState, JointVelocityCommand, SensorSample};
use std::cell::UnsafeCell;
use std::ffi::CString;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The shared region, laid out once by the initiator.
#[repr(C)]
struct Region {
    /// Bumped after each sample is written (futex word).
    sample_seq: AtomicU32,
    /// Bumped after each command is written (futex word).
    command_seq: AtomicU32,
    /// Set to 1 by the responder once it mapped the region.
    attached: AtomicU32,
    joint: UnsafeCell<JointState>,
    sensor: UnsafeCell<SensorSample>,
    command: UnsafeCell<JointVelocityCommand>,
}

/// A `MAP_SHARED` mapping of the region file.
struct Mapping {
    region: *mut Region,
    path: Option<CString>,
}

impl Mapping {
    /// Opens (`create`: creates and sizes) the region file at `path`.
    fn open(path: &str, create: bool) -> Result<Self> {
        let c = CString::new(path).context("region path")?;
        let flags = libc::O_RDWR | libc::O_CLOEXEC | if create { libc::O_CREAT } else { 0 };
        // SAFETY: `c` is a valid NUL-terminated path.
        let fd = unsafe { libc::open(c.as_ptr(), flags, 0o600) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error()).context(format!("cannot open {path}"));
        }
        let size = std::mem::size_of::<Region>();
        // SAFETY: `fd` is an open file; a size > 0; the mapping is checked below.
        let ptr = unsafe {
            if create && libc::ftruncate(fd, size as libc::off_t) != 0 {
                libc::close(fd);
                return Err(std::io::Error::last_os_error()).context("cannot size the region");
            }
            let p = libc::mmap(
                std::ptr::null_mut(),
                size,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                fd,
                0,
            );
            libc::close(fd);
            p
        };
        if ptr == libc::MAP_FAILED {
            return Err(std::io::Error::last_os_error()).context("cannot map the region");
        }
        // A fresh file is zero-filled: every word 0, every payload all-zero
        // (a valid value of these plain-old-data types).
        Ok(Self {
            region: ptr.cast(),
            path: create.then_some(c),
        })
    }

    fn region(&self) -> &Region {
        // SAFETY: mapped for the whole life of `self`, aligned to a page.
        unsafe { &*self.region }
    }
}

impl Drop for Mapping {
    fn drop(&mut self) {
        // SAFETY: the mapping of `open`, unmapped once.
        unsafe {
            libc::munmap(self.region.cast(), std::mem::size_of::<Region>());
            if let Some(p) = &self.path {
                libc::unlink(p.as_ptr());
            }
        }
    }
}

/// Wakes one waiter on `word` (shared futex: the peer is another process).
fn wake(word: &AtomicU32) {
    // SAFETY: `word` is a valid, aligned u32 in shared memory.
    unsafe {
        libc::syscall(libc::SYS_futex, word.as_ptr(), libc::FUTEX_WAKE, 1);
    }
}

/// Waits until `word` differs from `seen` or `deadline` (CLOCK_MONOTONIC, ns)
/// passes; the new value, or `None` on timeout.
fn wait_change(word: &AtomicU32, seen: u32, deadline_ns: u64, wait: Wait) -> Option<u32> {
    loop {
        let now = word.load(Ordering::Acquire);
        if now != seen {
            return Some(now);
        }
        if crate::now_ns() >= deadline_ns {
            return None;
        }
        match wait {
            Wait::Spin => core::hint::spin_loop(),
            Wait::Block => {
                let ts = libc::timespec {
                    tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
                    tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
                };
                // SAFETY: valid word and timespec; an absolute monotonic
                // deadline (BITSET without FUTEX_CLOCK_REALTIME).
                unsafe {
                    libc::syscall(
                        libc::SYS_futex,
                        word.as_ptr(),
                        libc::FUTEX_WAIT_BITSET,
                        seen,
                        &ts as *const libc::timespec,
                        std::ptr::null::<u32>(),
                        libc::FUTEX_BITSET_MATCH_ANY,
                    );
                }
            }
        }
    }
}

fn deadline_after(timeout: Duration) -> u64 {
    crate::now_ns().saturating_add(timeout.as_nanos() as u64)
}

/// The sample side: creates the region.
pub struct FutexInitiator {
    map: Mapping,
    wait: Wait,
    command_seen: u32,
}

impl FutexInitiator {
    pub fn new(path: &str, wait: Wait) -> Result<Self> {
        Ok(Self {
            map: Mapping::open(path, true)?,
            wait,
            command_seen: 0,
        })
    }
}

impl Initiator for FutexInitiator {
    fn peer_connected(&self) -> bool {
        self.map.region().attached.load(Ordering::Acquire) == 1
    }

    fn send(&mut self, joint: &JointState, sensor: &SensorSample) -> Result<()> {
        let r = self.map.region();
        // SAFETY: ping-pong: the responder reads these only after the bump below.
        unsafe {
            *r.joint.get() = *joint;
            *r.sensor.get() = *sensor;
        }
        r.sample_seq.fetch_add(1, Ordering::Release);
        wake(&r.sample_seq);
        Ok(())
    }

    fn receive(&mut self, timeout: Duration) -> Result<Option<JointVelocityCommand>> {
        let r = self.map.region();
        let deadline = deadline_after(timeout);
        Ok(
            wait_change(&r.command_seq, self.command_seen, deadline, self.wait).map(|s| {
                self.command_seen = s;
                // SAFETY: written before the release bump we acquired.
                unsafe { *r.command.get() }
            }),
        )
    }
}

/// The command side: maps the initiator's region.
pub struct FutexResponder {
    map: Mapping,
    wait: Wait,
    sample_seen: u32,
}

impl FutexResponder {
    pub fn attach(path: &str, timeout: Duration, wait: Wait) -> Result<Self> {
        let until = Instant::now() + timeout;
        let map = loop {
            match Mapping::open(path, false) {
                Ok(m) => break m,
                Err(_) if Instant::now() < until => std::thread::sleep(Duration::from_millis(5)),
                Err(e) => return Err(e),
            }
        };
        let r = map.region();
        let sample_seen = r.sample_seq.load(Ordering::Acquire);
        r.attached.store(1, Ordering::Release);
        Ok(Self {
            map,
            wait,
            sample_seen,
        })
    }
}

impl Responder for FutexResponder {
    fn receive(&mut self, timeout: Duration) -> Result<Option<(JointState, SensorSample)>> {
        let r = self.map.region();
        let deadline = deadline_after(timeout);
        Ok(
            wait_change(&r.sample_seq, self.sample_seen, deadline, self.wait).map(|s| {
                self.sample_seen = s;
                // SAFETY: written before the release bump we acquired.
                unsafe { (*r.joint.get(), *r.sensor.get()) }
            }),
        )
    }

    fn send(&mut self, command: &JointVelocityCommand) -> Result<()> {
        let r = self.map.region();
        // SAFETY: the initiator reads it only after the bump below.
        unsafe { *r.command.get() = *command };
        r.command_seq.fetch_add(1, Ordering::Release);
        wake(&r.command_seq);
        Ok(())
    }
}

/// The region file of one run.
pub fn region_path(tag: &str) -> Result<String> {
    let dir = std::path::Path::new("/dev/shm");
    if !dir.is_dir() {
        return Err(anyhow!("/dev/shm is missing: the futex transport needs it"));
    }
    Ok(dir
        .join(format!("transport-bench-{tag}"))
        .display()
        .to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_written_in_one_mapping_is_read_and_answered_through_another() {
        let path = region_path(&format!("unit-{}", std::process::id())).unwrap();
        let mut i = FutexInitiator::new(&path, Wait::Block).unwrap();
        assert!(!i.peer_connected(), "nobody attached yet");
        let mut r = FutexResponder::attach(&path, Duration::from_secs(1), Wait::Block).unwrap();
        assert!(i.peer_connected(), "the responder marked itself attached");
        let j = JointState {
            seq: 5,
            stamp_ns: 42,
            ..JointState::default()
        };
        i.send(&j, &SensorSample::default()).unwrap();
        let (got, _) = r
            .receive(Duration::from_millis(100))
            .unwrap()
            .expect("a sample");
        assert_eq!((got.seq, got.stamp_ns), (5, 42), "the sample crossed");
        r.send(&crate::answer(&got, &SensorSample::default(), 1))
            .unwrap();
        let c = i
            .receive(Duration::from_millis(100))
            .unwrap()
            .expect("an answer");
        assert_eq!(c.joint_stamp_ns, 42, "the answer echoes the stamp");
        assert!(
            i.receive(Duration::from_millis(5)).unwrap().is_none(),
            "no second answer: the wait times out at its absolute deadline"
        );
    }
}
