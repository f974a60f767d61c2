//! `Telemetry`: one record per daemon tick, for watchers.

use crate::{FixedText, FORMAT_VERSION, MAX_JOINTS, MAX_POINTS, MAX_WEIGHTS};
use iceoryx2::prelude::ZeroCopySend;

/// Published by the daemon on `<ns>/telemetry` after every tick.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::Telemetry")]
pub struct Telemetry {
    pub format_version: u32,
    /// Fault bits (`codes::fault`), 0 when healthy.
    pub fault: u32,
    pub seq: u64,
    pub stamp_ns: u64,
    pub tick: u64,
    /// Active scheme name.
    pub scheme: FixedText<16>,
    /// Scheme blended out of (empty when not switching).
    pub blend_from: FixedText<16>,
    /// Blend factor of the new scheme, 0..1 (1 = switch done).
    pub blend: f64,
    /// ‖e‖ of the main task (normalized image units for IBVS).
    pub error_norm: f64,
    /// RMS feature error in pixels (NaN when not an image task).
    pub error_px: f64,
    /// Command sent this tick.
    pub dq: [f64; MAX_JOINTS],
    /// Joint positions used this tick.
    pub q: [f64; MAX_JOINTS],
    /// Distance of each joint to its nearest limit as a fraction of its range
    /// (0 at a limit, 0.5 in the middle).
    pub joint_limit_distance: [f64; MAX_JOINTS],
    /// Gain λ in use (1/s).
    pub lambda: f64,
    /// Secondary cost value (projection schemes), NaN when none.
    pub secondary_cost: f64,
    /// Rank of the main task Jacobian.
    pub task_rank: u32,
    /// Rank of the null-space projector (free directions).
    pub projector_rank: u32,
    /// Number of active constraints (weight > 0).
    pub active_constraints: u32,
    /// Number of entries of `weights` in use.
    pub n_weights: u32,
    /// Constraint weights h_i (fusion / weighted schemes).
    pub weights: [f64; MAX_WEIGHTS],
    /// Local-minimum escape factor α (1 when unused).
    pub alpha: f64,
    /// Control law compute time this tick, ns.
    pub compute_ns: u64,
    /// Whole tick time (read, compute, publish), ns.
    pub tick_ns: u64,
    /// Wake-up time minus deadline this tick, ns.
    pub wake_jitter_ns: i64,
    /// Ticks whose work ended after the next deadline, since start.
    pub missed_deadlines: u64,
    /// Worst control law compute time since start, ns.
    pub worst_compute_ns: u64,
    /// Number of image points in `points_px` / `desired_px`.
    pub n_points: u32,
    /// 1 when the acceleration / jerk limits (`[shaping]`) changed this
    /// tick's command, else 0.
    pub shaped: u32,
    /// Current image points, pixels (u, v).
    pub points_px: [[f64; 2]; MAX_POINTS],
    /// Desired image points, pixels (u, v).
    pub desired_px: [[f64; 2]; MAX_POINTS],
    /// How the loop is timed (`timing_mode`: clock, locked, locked-spin, lockstep, locked-hybrid).
    pub timing_mode: u32,
    /// What started this tick (`tick_cause`: its deadline or a new sample).
    pub tick_cause: u32,
    /// Seq of the joint sample this tick used (0 when none).
    pub joint_seq: u64,
    /// Stamp of that joint sample (plant clock = CLOCK_MONOTONIC), ns.
    pub sample_stamp_ns: u64,
    /// When servod read it (drained it from its subscriber), ns.
    pub sample_read_ns: u64,
    /// When servod published this tick's command, ns.
    pub command_published_ns: u64,
    /// Phase of the tick: its wake-up time minus `sample_stamp_ns`, ns.
    pub phase_ns: i64,
}

/// `Telemetry::timing_mode` codes.
pub mod timing_mode {
    /// Ticks on servod's own absolute deadlines, at any phase to the plant.
    pub const CLOCK: u32 = 0;
    /// Ticks when the plant's samples arrive (its event), deadline as fallback.
    pub const LOCKED: u32 = 1;
    /// As `LOCKED`, busy-polling the subscriber instead of waiting for the event.
    pub const LOCKED_SPIN: u32 = 2;
    /// Answers each sample once, in simulated time.
    pub const LOCKSTEP: u32 = 3;
    /// As `LOCKED`, busy-polling only in a short window around the instant
    /// the next sample is due, waiting for the event outside it.
    pub const LOCKED_HYBRID: u32 = 4;

    /// The name the CLI and the reports use.
    pub fn name(code: u32) -> &'static str {
        match code {
            CLOCK => "clock",
            LOCKED => "locked",
            LOCKED_SPIN => "locked-spin",
            LOCKSTEP => "lockstep",
            LOCKED_HYBRID => "locked-hybrid",
            _ => "unknown",
        }
    }
}

/// `Telemetry::tick_cause` codes.
pub mod tick_cause {
    /// The tick's own deadline (clock mode, or a locked loop's fallback).
    pub const DEADLINE: u32 = 0;
    /// The plant's new samples (locked mode, lockstep).
    pub const SAMPLE: u32 = 1;
}

impl Default for Telemetry {
    fn default() -> Self {
        Self {
            format_version: FORMAT_VERSION,
            fault: 0,
            seq: 0,
            stamp_ns: 0,
            tick: 0,
            scheme: FixedText::default(),
            blend_from: FixedText::default(),
            blend: 1.0,
            error_norm: 0.0,
            error_px: f64::NAN,
            dq: [0.0; MAX_JOINTS],
            q: [0.0; MAX_JOINTS],
            joint_limit_distance: [0.0; MAX_JOINTS],
            lambda: 0.0,
            secondary_cost: f64::NAN,
            task_rank: 0,
            projector_rank: 0,
            active_constraints: 0,
            n_weights: 0,
            weights: [0.0; MAX_WEIGHTS],
            alpha: 1.0,
            compute_ns: 0,
            tick_ns: 0,
            wake_jitter_ns: 0,
            missed_deadlines: 0,
            worst_compute_ns: 0,
            n_points: 0,
            shaped: 0,
            points_px: [[0.0; 2]; MAX_POINTS],
            desired_px: [[0.0; 2]; MAX_POINTS],
            timing_mode: timing_mode::CLOCK,
            tick_cause: tick_cause::DEADLINE,
            joint_seq: 0,
            sample_stamp_ns: 0,
            sample_read_ns: 0,
            command_published_ns: 0,
            phase_ns: 0,
        }
    }
}
