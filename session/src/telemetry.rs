//! Subscribers of `<ns>/telemetry` (daemon) and `<ns>/joint_state` (plant).
//!
//! Publish-subscribe wakes nobody, so the readers poll at a short period; the
//! telemetry buffer (16 samples at 1 kHz) leaves 16 ms of slack. Samples lost
//! to overflow are counted from gaps in `seq`.

use crate::rpc::{NotRunning, Session};
use anyhow::{anyhow, Context, Result};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use shm_types::services::qos;
use shm_types::{JointState, SensorSample, Telemetry};
use std::time::{Duration, Instant};

/// How long to wait for the first sample before declaring the publisher absent.
pub const FIRST_SAMPLE_TIMEOUT: Duration = Duration::from_millis(1500);

/// A running stream that stays silent this long has stopped.
pub const STALL_TIMEOUT: Duration = Duration::from_secs(2);

/// Poll period of the readers.
pub const POLL: Duration = Duration::from_micros(500);

/// Open errors that mean "the service exists with other settings": retry with `open()`.
fn is_qos_mismatch(e: PublishSubscribeOpenError) -> bool {
    use PublishSubscribeOpenError as E;
    matches!(
        e,
        E::DoesNotSupportRequestedMinBufferSize
            | E::DoesNotSupportRequestedMinHistorySize
            | E::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | E::DoesNotSupportRequestedAmountOfPublishers
            | E::DoesNotSupportRequestedAmountOfSubscribers
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::IncompatibleOverflowBehavior
            | E::IncompatibleAttributes
    )
}

/// A subscriber of one sample type plus its service (kept alive with it).
pub struct Reader<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    service: PubSubFactory<ipc::Service, T, ()>,
    subscriber: Subscriber<ipc::Service, T, ()>,
    last_seq: Option<u64>,
    /// Samples missed (gaps in `seq`) since the reader was opened.
    pub dropped: u64,
}

/// Sequence number of a sample, for gap counting.
pub trait Sequenced {
    fn seq(&self) -> u64;
}

/// A payload a [`Reader`] reads.
pub trait Stream: std::fmt::Debug + ZeroCopySend + Copy + Sequenced + 'static {}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + Sequenced + 'static> Stream for T {}

impl Sequenced for Telemetry {
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl Sequenced for JointState {
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl Sequenced for SensorSample {
    fn seq(&self) -> u64 {
        self.seq
    }
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + Sequenced + 'static> Reader<T> {
    fn new(service: PubSubFactory<ipc::Service, T, ()>, what: &str) -> Result<Self> {
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow!("{e:?}"))
            .with_context(|| format!("cannot subscribe to {what}"))?;
        Ok(Self {
            service,
            subscriber,
            last_seq: None,
            dropped: 0,
        })
    }

    /// Number of publishers connected to the service now.
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// The next buffered sample, if any.
    pub fn next(&mut self) -> Result<Option<T>> {
        let Some(sample) = self.subscriber.receive().map_err(|e| anyhow!("{e:?}"))? else {
            return Ok(None);
        };
        let value = *sample;
        let seq = value.seq();
        if let Some(last) = self.last_seq {
            self.dropped += seq.saturating_sub(last).saturating_sub(1);
        }
        self.last_seq = Some(seq);
        Ok(Some(value))
    }

    /// Drains the buffer and returns the newest sample, if any.
    pub fn latest(&mut self) -> Result<Option<T>> {
        let mut newest = None;
        while let Some(value) = self.next()? {
            newest = Some(value);
        }
        Ok(newest)
    }

    /// Waits up to `timeout` for a sample; `Ok(None)` when none came.
    pub fn wait_next(&mut self, timeout: Duration) -> Result<Option<T>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(value) = self.next()? {
                return Ok(Some(value));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            std::thread::sleep(POLL);
        }
    }
}

/// Subscribes to `<ns>/telemetry`, creating it with the shared `services::qos`
/// settings (the daemon's) if needed.
pub fn open_telemetry(session: &Session) -> Result<Reader<Telemetry>> {
    let what = &session.names.telemetry;
    let name = session.service_name(what)?;
    let builder = || {
        session
            .node
            .service_builder(&name)
            .publish_subscribe::<Telemetry>()
    };
    let service = match builder()
        .history_size(qos::HISTORY)
        .subscriber_max_buffer_size(qos::TELEMETRY_BUFFER)
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
    {
        Ok(s) => s,
        Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(e))
            if is_qos_mismatch(e) =>
        {
            builder()
                .open()
                .with_context(|| format!("cannot open {what}"))?
        }
        Err(e) => return Err(e).with_context(|| format!("cannot open {what}")),
    };
    Reader::new(service, what)
}

/// Subscribes to `<ns>/joint_state` (opened only: the plant owns its settings).
pub fn open_joint_state(session: &Session) -> Result<Reader<JointState>> {
    open_plant_stream(session, &session.names.joint_state)
}

/// Subscribes to `<ns>/sensor` (opened only: the plant owns its settings).
pub fn open_sensor(session: &Session) -> Result<Reader<SensorSample>> {
    open_plant_stream(session, &session.names.sensor)
}

fn open_plant_stream<T: Stream>(session: &Session, what: &str) -> Result<Reader<T>> {
    let name = session.service_name(what)?;
    let service = match session
        .node
        .service_builder(&name)
        .publish_subscribe::<T>()
        .open()
    {
        Ok(s) => s,
        Err(PublishSubscribeOpenError::DoesNotExist) => {
            return Err(NotRunning::plant(&session.namespace).into())
        }
        Err(e) => return Err(e).with_context(|| format!("cannot open {what}")),
    };
    Reader::new(service, what)
}

/// With no publisher at all after this long, the daemon is not running.
pub const NO_PUBLISHER_TIMEOUT: Duration = Duration::from_millis(500);

/// The first telemetry sample, or a "no servod" error: after
/// `NO_PUBLISHER_TIMEOUT` when nobody publishes, after `FIRST_SAMPLE_TIMEOUT`
/// when a publisher exists but sends nothing.
pub fn first_telemetry(reader: &mut Reader<Telemetry>, ns: &str) -> Result<Telemetry> {
    let start = Instant::now();
    loop {
        if let Some(t) = reader.next()? {
            return Ok(t);
        }
        let waited = start.elapsed();
        if waited >= NO_PUBLISHER_TIMEOUT && reader.publishers() == 0 {
            return Err(NotRunning::servod(ns).into());
        }
        if waited >= FIRST_SAMPLE_TIMEOUT {
            return Err(anyhow!(
                "servod on namespace {ns} publishes no telemetry (waited {:.1} s)",
                waited.as_secs_f64()
            ));
        }
        std::thread::sleep(POLL);
    }
}

/// Decides which samples of a stream to print: at most `rate_hz` per second
/// of sample time (`stamp_ns`), or all when no rate is given.
#[derive(Debug, Clone)]
pub struct Decimator {
    min_gap_ns: u64,
    last_ns: Option<u64>,
}

impl Decimator {
    pub fn new(rate_hz: Option<f64>) -> Self {
        let min_gap_ns = match rate_hz {
            Some(r) if r > 0.0 && r.is_finite() => (1e9 / r) as u64,
            _ => 0,
        };
        Self {
            min_gap_ns,
            last_ns: None,
        }
    }

    /// True when the sample stamped `stamp_ns` should be printed.
    pub fn take(&mut self, stamp_ns: u64) -> bool {
        match self.last_ns {
            Some(last) if stamp_ns.saturating_sub(last) < self.min_gap_ns && stamp_ns >= last => {
                false
            }
            _ => {
                self.last_ns = Some(stamp_ns);
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimator_keeps_one_sample_per_period() {
        let mut d = Decimator::new(Some(10.0));
        let kept: Vec<u64> = (0..=300u64)
            .map(|ms| ms * 1_000_000)
            .filter(|&t| d.take(t))
            .collect();
        assert_eq!(kept.len(), 4, "0, 100, 200, 300 ms at 10 Hz: {kept:?}");
        assert_eq!(kept[1], 100_000_000, "second sample 100 ms later");
    }

    #[test]
    fn decimator_without_rate_keeps_every_sample() {
        let mut d = Decimator::new(None);
        assert!((0..50).all(|i| d.take(i)), "no rate: every sample passes");
    }

    #[test]
    fn decimator_restarts_when_the_clock_goes_back() {
        let mut d = Decimator::new(Some(1.0));
        assert!(d.take(5_000_000_000), "first");
        assert!(d.take(1_000_000_000), "a daemon restart resets the stamps");
    }
}
