//! The FCI loop: one thread, franka-rs's active joint-velocity control
//! (`read_once` / `write_once`), one pass per robot state.
//!
//! Each cycle: read the robot state → publish `JointState` and notify
//! `sample_event` → take servod's newest valid command (waiting up to
//! `answer_wait` for the one answering this very sample) → serve
//! `plant_control` → shape the target (zero after the watchdog, while
//! stopping, or outside velocity control) to the velocity envelope and the
//! acceleration and jerk limits → write it. Outside a motion the loop reads
//! the state stream (`Robot::read_once`) and publishes it the same way.
//!
//! Modes: `Idle` (no motion; `Stopped`, or `EmergencyStop` after an e-stop
//! or while the user stop is pressed) → `Enable` runs franka-rs's automatic
//! error recovery when the robot is in a reflex, then starts the motion →
//! `Moving` (`VelocityControl`) → `Stop` ramps to rest and finishes the
//! motion (`Stopping`, reported `Stopped`) → `Idle`. `EmergencyStop` ends
//! the motion at once (franka-rs cancels it: the robot's own stop). A
//! reflex or a communication abort ends the motion with an error: the plant
//! reports `Stopped` with `plant_flag::ROBOT_FAULT` and the robot's message
//! until an `Enable` recovers.

use crate::command::CommandSlot;
use crate::io::ArmIo;
use crate::limits::Limits;
use crate::limits::N;
use crate::shaper::Shaper;
use crate::stats::CycleStats;
use franka::{motion_finished, FrankaError, JointVelocities, MoveControllerMode, Robot, RobotMode};
use realtime::clock::now_ns;
use shm_types::{
    limit, plant_flag, FixedText, JointState, PlantRequest, PlantRequestCode, PlantResponse,
    PlantState, ResponseCode, RobotCode, FORMAT_VERSION, LIMIT_FLAGS_PAD, MAX_JOINTS,
};
use std::sync::atomic::{AtomicBool, Ordering};

/// Loop settings.
#[derive(Debug, Clone, Copy)]
pub struct LoopConfig {
    pub limits: Limits,
    /// No valid command for longer → target zero, ns.
    pub watchdog_ns: u64,
    /// How long a cycle waits for servod's answer to its sample, ns (0: never).
    pub answer_wait_ns: u64,
    /// Start the motion at once (as if `Enable` came first).
    pub enable_at_start: bool,
    /// Exit after this long (monotonic ns), if set.
    pub end_ns: Option<u64>,
}

/// What the loop reports (plant side), besides the stats.
#[derive(Debug)]
struct Status {
    state: PlantState,
    fault: Option<String>,
    limit_hit: bool,
    seq: u64,
    /// Seq of the last servod command written (kept through the watchdog:
    /// servod flags a plant that reports a seq it did not send).
    applied_seq: u64,
    last: JointState,
}

impl Default for Status {
    fn default() -> Self {
        Self {
            state: PlantState::Stopped,
            fault: None,
            limit_hit: false,
            seq: 0,
            applied_seq: 0,
            last: JointState::default(),
        }
    }
}

/// What a request asks of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ask {
    Nothing,
    Enable,
    Stop,
    EStop,
}

/// Runs until `stop` is set (a stop ramps an active motion to rest first)
/// or the connection is lost (an error).
pub fn run(
    robot: &Robot,
    io: &mut ArmIo,
    cfg: &LoopConfig,
    stop: &AtomicBool,
    stats: &mut CycleStats,
) -> anyhow::Result<()> {
    let mut st = Status::default();
    let mut slot = CommandSlot::default();
    let mut enable = cfg.enable_at_start;
    loop {
        if stop.load(Ordering::Relaxed) || cfg.end_ns.is_some_and(|e| now_ns() >= e) {
            return Ok(());
        }
        if enable {
            enable = false;
            if let Err(e) = start_motion(robot, io, cfg, stop, stats, &mut st, &mut slot) {
                // The connection itself failed: nothing more to publish.
                if matches!(e, FrankaError::Network(_)) {
                    return Err(anyhow::anyhow!("connection to the robot lost: {e}"));
                }
                st.state = PlantState::Stopped;
                st.fault = Some(e.to_string());
                tracing::warn!("motion ended by the robot: {e}");
            }
            continue;
        }
        let rs = robot
            .read_once()
            .map_err(|e| anyhow::anyhow!("cannot read the robot state: {e}"))?;
        let user_stop = rs.robot_mode == RobotMode::UserStopped;
        let shown = if user_stop {
            PlantState::EmergencyStop
        } else {
            st.state
        };
        publish(io, cfg, &mut st, &rs, shown, false);
        io.drain_commands(|_| {});
        match serve(io, &st) {
            Ask::Enable => enable = true,
            Ask::Stop => st.state = PlantState::Stopped,
            Ask::EStop => st.state = PlantState::EmergencyStop,
            Ask::Nothing => {}
        }
        stats.idle_cycles += 1;
    }
}

/// Recovers from a reflex if needed, starts the motion and runs it until it
/// ends: `Ok` after a stop or an e-stop, `Err` when the robot ended it.
fn start_motion(
    robot: &Robot,
    io: &mut ArmIo,
    cfg: &LoopConfig,
    stop: &AtomicBool,
    stats: &mut CycleStats,
    st: &mut Status,
    slot: &mut CommandSlot,
) -> Result<(), FrankaError> {
    let rs = robot.read_once()?;
    if rs.robot_mode == RobotMode::Reflex || rs.current_errors.any() {
        tracing::info!(
            "robot in {:?} ({:?}): automatic error recovery",
            rs.robot_mode,
            rs.current_errors.names()
        );
        robot.automatic_error_recovery()?;
        stats.recoveries += 1;
    }
    st.fault = None;
    slot.clear();
    let mut ctl = robot.start_joint_velocity_control(MoveControllerMode::JointImpedance)?;
    st.state = PlantState::VelocityControl;
    stats.motions += 1;
    tracing::info!("motion started: joint velocity control");
    let mut shaper: Option<Shaper> = None;
    let mut stopping = false;
    loop {
        let (rs, period) = ctl.read_once()?;
        let t_read = now_ns();
        let shaper = shaper.get_or_insert_with(|| Shaper::start(rs.dq_d, rs.ddq_d));
        let shown = if stopping {
            PlantState::Stopped
        } else {
            PlantState::VelocityControl
        };
        let target = slot.target(t_read, cfg.watchdog_ns);
        let seq = st.seq + 1;
        publish(io, cfg, st, &rs, shown, target.watchdog && !stopping);
        // The newest command; when servod is locked to our samples its
        // answer to this one comes within tens of µs: wait for it, briefly.
        let deadline = t_read + cfg.answer_wait_ns;
        let answered = io.wait_for_answer(deadline, |io| {
            io.drain_commands(|c| slot.offer(c, now_ns()));
            cfg.answer_wait_ns == 0 || slot.target(now_ns(), cfg.watchdog_ns).joint_seq == seq
        });
        match serve(io, st) {
            Ask::Stop => stopping = true,
            Ask::EStop => {
                st.state = PlantState::EmergencyStop;
                stats.estops += 1;
                tracing::warn!("emergency stop: motion cancelled");
                return Ok(()); // dropping `ctl` cancels the motion (StopMove)
            }
            // Enable during a stop's ramp: back to velocity control.
            Ask::Enable => stopping = false,
            Ask::Nothing => {}
        }
        if stop.load(Ordering::Relaxed) || cfg.end_ns.is_some_and(|e| now_ns() >= e) {
            stopping = true;
        }
        let now = now_ns();
        let target = slot.target(now, cfg.watchdog_ns);
        let dq = if stopping || target.watchdog {
            [0.0; N]
        } else {
            target.dq
        };
        let (lo, hi) = envelope(robot, cfg, &rs.q);
        let dt = period.as_secs_f64().clamp(1e-3, 2e-2);
        let flags = shaper.step(&dq, &lo, &hi, &cfg.limits, dt);
        st.last.limit_flags = limit_flags(&cfg.limits, &rs.q, &flags.saturated);
        if stopping && shaper.at_rest(1e-4) {
            ctl.write_once(&motion_finished(JointVelocities::new([0.0; N])), None)?;
            st.state = PlantState::Stopped;
            tracing::info!("motion finished: arm at rest");
            return Ok(());
        }
        ctl.write_once(&JointVelocities::new(shaper.v), None)?;
        let t_write = now_ns();
        if stats.cycles.is_multiple_of(250) {
            tracing::debug!(
                "cycle {}: written dq1 {:.4}, measured {:.4}, robot dq_d {:.4}, target {:.4}, watchdog {}, dt {:.4}",
                stats.cycles, shaper.v[0], rs.dq[0], rs.dq_d[0], dq[0], target.watchdog, dt
            );
        }
        if !(stopping || target.watchdog) {
            st.applied_seq = target.seq;
        }
        stats.record_cycle(
            &rs,
            period.as_secs_f64(),
            t_read,
            t_write,
            &target,
            answered,
        );
    }
}

/// The velocity envelope at `q`: the robot's position-based limits and ours.
fn envelope(robot: &Robot, cfg: &LoopConfig, q: &[f64; N]) -> ([f64; N], [f64; N]) {
    let lower = robot.lower_joint_velocity_limits(q);
    let upper = robot.upper_joint_velocity_limits(q);
    cfg.limits.envelope(q, &lower, &upper)
}

/// `limit` bits of each joint: at a position margin, or its target clamped.
fn limit_flags(l: &Limits, q: &[f64; N], saturated: &[bool; N]) -> [u8; MAX_JOINTS] {
    let mut out = [0u8; MAX_JOINTS];
    for i in 0..N {
        let margin = crate::limits::POSITION_MARGIN_RAD;
        if q[i] <= l.q_min[i] + margin {
            out[i] |= limit::AT_LOWER;
        }
        if q[i] >= l.q_max[i] - margin {
            out[i] |= limit::AT_UPPER;
        }
        if saturated[i] {
            out[i] |= limit::SATURATED;
        }
    }
    out
}

/// Builds and publishes this cycle's `JointState`.
fn publish(
    io: &mut ArmIo,
    cfg: &LoopConfig,
    st: &mut Status,
    rs: &franka::RobotState,
    shown: PlantState,
    watchdog: bool,
) {
    st.seq += 1;
    let mut js = JointState {
        format_version: FORMAT_VERSION,
        robot: RobotCode::Urdf.code(),
        seq: st.seq,
        stamp_ns: now_ns(),
        sim_time_ns: (rs.time.as_secs_f64() * 1e9) as u64,
        n_joints: N as u32,
        plant_state: shown.code(),
        plant_flags: 0,
        limit_flags: st.last.limit_flags,
        _pad: [0; LIMIT_FLAGS_PAD],
        _pad2: 0,
        q: [0.0; MAX_JOINTS],
        dq: [0.0; MAX_JOINTS],
        q_min: [0.0; MAX_JOINTS],
        q_max: [0.0; MAX_JOINTS],
        applied_command_seq: st.applied_seq,
    };
    js.q[..N].copy_from_slice(&rs.q);
    js.dq[..N].copy_from_slice(&rs.dq);
    js.q_min[..N].copy_from_slice(&cfg.limits.q_min);
    js.q_max[..N].copy_from_slice(&cfg.limits.q_max);
    if js
        .limit_flags
        .iter()
        .any(|f| f & (limit::AT_LOWER | limit::AT_UPPER) != 0)
    {
        st.limit_hit = true;
    }
    if watchdog {
        js.plant_flags |= plant_flag::WATCHDOG;
    }
    if st.limit_hit {
        js.plant_flags |= plant_flag::LIMIT_HIT;
    }
    if st.fault.is_some() {
        js.plant_flags |= plant_flag::ROBOT_FAULT;
    }
    st.last = js;
    io.publish(&js);
}

/// Serves pending requests; returns the last state change asked for.
fn serve(io: &mut ArmIo, st: &Status) -> Ask {
    let mut ask = Ask::Nothing;
    io.serve_requests(|req| {
        let (code, msg, a) = answer(req, st);
        if a != Ask::Nothing {
            ask = a;
        }
        let mut r = PlantResponse {
            format_version: FORMAT_VERSION,
            code: code.code(),
            id: req.id,
            message: FixedText::new(&msg),
            _pad: 0,
            joint_state: st.last,
        };
        if a == Ask::EStop {
            r.joint_state.plant_state = PlantState::EmergencyStop.code();
        }
        r
    });
    ask
}

fn answer(req: &PlantRequest, st: &Status) -> (ResponseCode, String, Ask) {
    if req.format_version != FORMAT_VERSION {
        return (
            ResponseCode::Malformed,
            "format_version mismatch".into(),
            Ask::Nothing,
        );
    }
    let fault = st.fault.as_deref().unwrap_or("");
    match PlantRequestCode::try_from(req.code) {
        Ok(PlantRequestCode::Status) => {
            let msg = if fault.is_empty() {
                format!("{:?}", st.state)
            } else {
                format!("robot fault: {fault}")
            };
            (ResponseCode::Ok, msg, Ask::Nothing)
        }
        Ok(PlantRequestCode::Enable) => (ResponseCode::Ok, "enabling".into(), Ask::Enable),
        Ok(PlantRequestCode::Stop) => (ResponseCode::Ok, "stopping".into(), Ask::Stop),
        Ok(PlantRequestCode::EmergencyStop) => {
            (ResponseCode::Ok, "emergency stop".into(), Ask::EStop)
        }
        Ok(PlantRequestCode::Teleport) | Ok(PlantRequestCode::InjectFault) => (
            ResponseCode::Refused,
            "a real arm does not teleport or inject faults".into(),
            Ask::Nothing,
        ),
        Err(e) => (ResponseCode::Malformed, e.to_string(), Ask::Nothing),
    }
}
