//! Servoing a started rig: wait for servod, enable the plant, set the
//! target, switch to the scheme, and watch the error until it has settled
//! (`servoctl demo`, whatever started the processes).

use crate::demo_plan::DemoPlan;
use anyhow::{anyhow, Result};
use client::children::Children;
use client::interrupt::check_interrupt;
use client::output::DemoSummary;
use client::rpc::{self, ControlClient, NotRunning, Session};
use client::telemetry::{self, Reader};
use realtime::clock::now_ns;
use shm_types::{ControlRequest, FixedText, PlantRequestCode, PlantState, RequestCode, Telemetry};
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// How long the daemon and the plant get to come up.
pub const STARTUP_TIMEOUT: Duration = Duration::from_secs(10);

/// Progress report period.
const PROGRESS_PERIOD: Duration = Duration::from_millis(250);

/// Decides when the error has settled: `error_px < threshold_px` on every
/// sample for `settle` of sample time (`stamp_ns`). A NaN error (fault, no
/// image task) or one sample above the threshold restarts the window.
#[derive(Debug, Clone)]
pub struct ConvergenceDetector {
    threshold_px: f64,
    settle_ns: u64,
    below_since_ns: Option<u64>,
}

impl ConvergenceDetector {
    pub fn new(threshold_px: f64, settle: Duration) -> Self {
        Self {
            threshold_px,
            settle_ns: settle.as_nanos() as u64,
            below_since_ns: None,
        }
    }

    /// Feeds one sample; returns the stamp at which the settled window began
    /// once it has lasted `settle`.
    pub fn feed(&mut self, stamp_ns: u64, error_px: f64) -> Option<u64> {
        let below = error_px.is_finite() && error_px < self.threshold_px;
        if !below {
            self.below_since_ns = None;
            return None;
        }
        let since = *self.below_since_ns.get_or_insert(stamp_ns);
        (stamp_ns.saturating_sub(since) >= self.settle_ns).then_some(since)
    }
}

/// Polls `Status` until the daemon answers (children checked meanwhile).
pub fn wait_for_daemon(control: &ControlClient, children: &mut Children, ns: &str) -> Result<()> {
    let deadline = Instant::now() + STARTUP_TIMEOUT;
    loop {
        children.check_alive()?;
        check_interrupt()?;
        let error = match control.call(
            ControlRequest::new(RequestCode::Status),
            rpc::RESPONSE_TIMEOUT,
        ) {
            Ok(response) => match rpc::check(&response) {
                Ok(()) => return Ok(()),
                Err(refused) => return Err(refused.into()),
            },
            Err(e) => e,
        };
        if Instant::now() >= deadline {
            return Err(error.context(format!(
                "servod did not answer Status within {} s on namespace {ns}",
                STARTUP_TIMEOUT.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits for the plant's joint state and enables velocity control if the
/// plant is stopped (an emergency stop is left alone and reported).
pub fn ensure_plant_enabled(session: &Session, children: &mut Children) -> Result<()> {
    let deadline = Instant::now() + STARTUP_TIMEOUT;
    let mut reader = loop {
        children.check_alive()?;
        check_interrupt()?;
        match telemetry::open_joint_state(session) {
            Ok(r) => break r,
            Err(e) if e.is::<NotRunning>() && Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(50))
            }
            Err(e) => return Err(e.context("viper-sim did not come up")),
        }
    };
    let state = loop {
        children.check_alive()?;
        check_interrupt()?;
        if let Some(j) = reader.wait_next(Duration::from_millis(100))? {
            break j;
        }
        if Instant::now() >= deadline {
            return Err(anyhow!(
                "viper-sim publishes no joint state (waited {} s)",
                STARTUP_TIMEOUT.as_secs()
            ));
        }
    };
    match PlantState::try_from(state.plant_state) {
        Ok(PlantState::VelocityControl) => Ok(()),
        Ok(PlantState::Stopped) => {
            let response = rpc::plant_request(session, PlantRequestCode::Enable)?;
            if response.code == 0 {
                tracing::info!("plant enabled");
                Ok(())
            } else {
                Err(anyhow!("viper-sim refused Enable: {}", response.message))
            }
        }
        Ok(PlantState::EmergencyStop) => Err(anyhow!("viper-sim is in emergency stop")),
        Err(e) => Err(anyhow!("viper-sim reports an {e}")),
    }
}

/// Progress lines on stderr: rewritten in place on a terminal.
struct Progress {
    tty: bool,
    last: Option<Instant>,
    dirty: bool,
}

impl Progress {
    fn new() -> Self {
        Self {
            tty: std::io::stderr().is_terminal(),
            last: None,
            dirty: false,
        }
    }

    fn update(&mut self, elapsed: Duration, t: Option<&Telemetry>) {
        let now = Instant::now();
        if self
            .last
            .is_some_and(|l| now.duration_since(l) < PROGRESS_PERIOD)
        {
            return;
        }
        self.last = Some(now);
        let line = match t {
            Some(t) => format!(
                "t = {:6.2} s  error {:>9} px  ‖e‖ {:.3e}  fault {}",
                elapsed.as_secs_f64(),
                if t.error_px.is_finite() {
                    format!("{:.2}", t.error_px)
                } else {
                    "n/a".into()
                },
                t.error_norm,
                shm_types::fault::describe(t.fault)
            ),
            None => format!("t = {:6.2} s  (no telemetry yet)", elapsed.as_secs_f64()),
        };
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[K{line}");
            self.dirty = true;
        } else {
            let _ = writeln!(err, "{line}");
        }
    }

    fn finish(&mut self) {
        if self.dirty {
            eprintln!();
            self.dirty = false;
        }
    }
}

/// What the servoing loop saw.
struct Servoed {
    converged_at_ns: Option<u64>,
    last: Option<Telemetry>,
    samples: u64,
}

/// Reads telemetry until converged, `timeout`, Ctrl-C or a dead child.
fn servo(
    plan: &DemoPlan,
    reader: &mut Reader<Telemetry>,
    children: &mut Children,
    applied_tick: u64,
    started: Instant,
) -> Result<Servoed> {
    let mut detector = ConvergenceDetector::new(plan.threshold_px, plan.settle);
    let mut progress = Progress::new();
    let mut out = Servoed {
        converged_at_ns: None,
        last: None,
        samples: 0,
    };
    let mut last_sample = Instant::now();
    let result = loop {
        if let Err(e) = children.check_alive().and_then(|()| check_interrupt()) {
            break Err(e);
        }
        loop {
            match reader.next() {
                Ok(Some(t)) => {
                    out.samples += 1;
                    last_sample = Instant::now();
                    if t.tick < applied_tick {
                        continue;
                    }
                    out.last = Some(t);
                    if let Some(since) = detector.feed(t.stamp_ns, t.error_px) {
                        out.converged_at_ns = Some(since);
                        break;
                    }
                }
                Ok(None) => break,
                Err(e) => return Err(e),
            }
        }
        progress.update(started.elapsed(), out.last.as_ref());
        if out.converged_at_ns.is_some() || started.elapsed() >= plan.timeout {
            break Ok(());
        }
        if last_sample.elapsed() >= telemetry::STALL_TIMEOUT {
            break Err(anyhow!(
                "servod stopped publishing telemetry for {} s",
                telemetry::STALL_TIMEOUT.as_secs()
            ));
        }
        std::thread::sleep(telemetry::POLL);
    };
    progress.finish();
    result.map(|()| out)
}

/// Runs the whole demo and returns its summary (children stopped on return).
/// Waits for servod, enables the plant and servoes a rig whose processes
/// are started (`servoctl demo --robot franka-sim`).
pub fn servo_started_rig(
    plan: &DemoPlan,
    ns: &str,
    children: &mut Children,
) -> Result<DemoSummary> {
    let started = Instant::now();
    let session = Session::open(ns)?;
    let control = session.control()?;
    wait_for_daemon(&control, children, ns)?;
    ensure_plant_enabled(&session, children)?;
    servo_rig(plan, ns, &session, &control, children, started)
}

/// Sets the target, switches to the scheme, servoes and reports.
pub fn servo_rig(
    plan: &DemoPlan,
    ns: &str,
    session: &Session,
    control: &ControlClient,
    children: &mut Children,
    started: Instant,
) -> Result<DemoSummary> {
    let mut reader = telemetry::open_telemetry(session)?;

    let mut target = ControlRequest::new(RequestCode::SetTarget);
    target.values = plan.target;
    control.request(target)?;
    let mut switch = ControlRequest::new(RequestCode::Switch);
    switch.name = FixedText::new(&plan.scheme);
    let switch_ns = now_ns();
    let servo_started = Instant::now();
    let applied_tick = control.request(switch)?.applied_tick;
    eprintln!(
        "demo: servoing with {} from tick {applied_tick}",
        plan.scheme
    );

    let servoed = servo(plan, &mut reader, children, applied_tick, servo_started)?;
    let status = control.status()?;
    let final_error_px = servoed.last.map_or(status.error_px, |t| t.error_px);
    Ok(DemoSummary {
        namespace: ns.to_string(),
        scheme: plan.scheme.clone(),
        converged: servoed.converged_at_ns.is_some(),
        time_to_converge_s: servoed
            .converged_at_ns
            .map(|since| since.saturating_sub(switch_ns) as f64 * 1e-9),
        final_error_px,
        threshold_px: plan.threshold_px,
        settle_s: plan.settle.as_secs_f64(),
        timeout_s: plan.timeout.as_secs_f64(),
        elapsed_s: started.elapsed().as_secs_f64(),
        ticks: status.ticks,
        missed_deadlines: status.missed_deadlines,
        worst_compute_us: status.worst_compute_ns as f64 * 1e-3,
        faults: client::output::fault_names(status.fault),
        telemetry_samples: servoed.samples,
        telemetry_dropped: reader.dropped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn convergence_needs_the_error_below_threshold_for_the_whole_window() {
        let mut d = ConvergenceDetector::new(0.5, Duration::from_millis(200));
        assert_eq!(d.feed(0, 0.4), None, "window just opened");
        assert_eq!(d.feed(199 * MS, 0.4), None, "199 ms is not enough");
        assert_eq!(
            d.feed(200 * MS, 0.4),
            Some(0),
            "200 ms below: converged since t = 0"
        );
    }

    #[test]
    fn one_sample_above_threshold_restarts_the_window() {
        let mut d = ConvergenceDetector::new(0.5, Duration::from_millis(200));
        d.feed(0, 0.1);
        d.feed(100 * MS, 0.6);
        assert_eq!(d.feed(250 * MS, 0.1), None, "window restarted at 250 ms");
        assert_eq!(d.feed(450 * MS, 0.1), Some(250 * MS), "settled from 250 ms");
    }

    #[test]
    fn a_nan_error_never_counts_as_converged() {
        let mut d = ConvergenceDetector::new(0.5, Duration::ZERO);
        assert_eq!(
            d.feed(0, f64::NAN),
            None,
            "NaN (fault) is not below threshold"
        );
        assert_eq!(
            d.feed(MS, 0.49),
            Some(MS),
            "with no settle time one sample suffices"
        );
    }
}
