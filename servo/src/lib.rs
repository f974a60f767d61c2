//! servo: servod's visual-servoing control laws as a library.
//!
//! A 4-point IBVS task for the Franka Panda, read from its URDF, and one
//! `gpm` command (`examples/panda_ibvs.rs`, run by `cargo test -p servo`):
//!
#![doc = concat!("```\n", include_str!("../examples/panda_ibvs.rs"), "```")]
//!
//! The pieces, bottom-up:
//! - `observation`: what a tick reads (`Joints`, `ImagePoint`,
//!   `Observation`), in servo's own types: fill them from any driver.
//! - `task`: `TaskBuilder`, samples → e = s − s*, J = L_s cVe eJe, L_s*,
//!   the constrained features and the occluder's view (`TickInput`), in
//!   preallocated buffers.
//! - the laws, one module per paper, equations cited: `classic`
//!   (Chaumette & Hutchinson 2006), `gpm` (Marchand 1996), `directional`
//!   (Mansard 2005), `fusion` (Kermorgant 2011), `weighted` (Kermorgant
//!   2014), `hold`; `registry` builds them all by name.
//! - `linalg` and `small_svd` (SVD, pseudo-inverse, projectors in a fixed
//!   workspace), `costs` and `weights` (secondary costs, constraint
//!   weights), `params` (every law's parameter table).
//!
//! Pure functions of (task, robot state, parameters, preallocated
//! workspace) → joint velocities: no I/O, no clock, no allocation, no
//! panics in `ControlLaw::compute`. Every buffer is sized at construction
//! from `Dims`. servod's daemon wraps this crate with its loop, I/O,
//! configuration and recording.

/// The accessors every law writes alike, for a law with a `params:
/// ParamTable` field and a `NAME` constant in its module.
macro_rules! name_and_params {
    () => {
        fn name(&self) -> &'static str {
            NAME
        }

        fn params(&self) -> &ParamTable {
            &self.params
        }

        fn params_mut(&mut self) -> &mut ParamTable {
            &mut self.params
        }
    };
}

pub mod classic;
pub mod costs;
pub mod directional;
pub mod fusion;
pub mod gpm;
pub mod history;
pub mod hold;
pub mod linalg;
pub mod observation;
pub mod params;
pub mod prediction;
pub mod registry;
pub mod shaping;
pub mod small_svd;
pub mod task;
#[cfg(test)]
pub(crate) mod test_input;
pub mod weighted;
pub mod weights;

use faer::MatRef;
pub use params::{ParamError, ParamSpec, ParamTable};

/// Largest number of joints.
pub const MAX_DOF: usize = kinematics::MAX_DOF;

/// Sizes every law allocates for, once, at construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Largest main-task dimension m.
    pub max_task: usize,
    /// Largest number of constrained features p (joints + image + markers).
    pub max_constraints: usize,
    /// Number of joints n.
    pub dof: usize,
}

impl Dims {
    /// Sizes for the Viper s850 (or any 6-joint robot): 96 task rows, 96 constraints.
    pub const fn default_6dof() -> Self {
        Self {
            max_task: 96,
            max_constraints: 96,
            dof: 6,
        }
    }
}

/// The main task at this tick: e = s − s*, and its Jacobian in joint space.
#[derive(Clone, Copy)]
pub struct Task<'a> {
    /// Task error e = s − s* (m).
    pub e: &'a [f64],
    /// J = L_s cVe eJe with L_s at the current features (m × n).
    pub j: MatRef<'a, f64>,
    /// The same with L_s at the desired features, L_s* (m × n). Laws that
    /// offer the interaction-matrix choice (current / desired / mean) read it.
    pub j_desired: MatRef<'a, f64>,
    /// Scale from task units to pixels (px for IBVS, NaN for others), used
    /// only for reporting.
    pub px_per_unit: f64,
}

/// What a constrained feature measures (for telemetry and defaults).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConstraintKind {
    /// A joint position, limits [q_min, q_max].
    Joint,
    /// u or v of an eye-in-hand image point, limits the image bounds.
    ImageEyeInHand,
    /// u or v of a marker seen by the eye-to-hand camera.
    ImageEyeToHand,
}

/// Features that carry a constraint interval [s⁻, s⁺] (Kermorgant 2014 §II-B):
/// joint positions always come first (rows 0..n), then image coordinates.
#[derive(Clone, Copy)]
pub struct Constraints<'a> {
    /// Current value of each constrained feature (p).
    pub s: &'a [f64],
    /// Lower bound s⁻ (p).
    pub lower: &'a [f64],
    /// Upper bound s⁺ (p).
    pub upper: &'a [f64],
    /// What each one is (p).
    pub kind: &'a [ConstraintKind],
    /// Jacobian of the constrained features with respect to q (p × n).
    pub j: MatRef<'a, f64>,
}

/// The occluding object as seen in the image, for the occlusion cost of
/// Mansard 2005 §IV.
#[derive(Clone, Copy)]
pub struct OccluderView<'a> {
    /// Occluder image position (normalized x, y).
    pub x_o: [f64; 2],
    /// Jacobian of the occluder image position with respect to q (2 × n).
    pub j_o: MatRef<'a, f64>,
    /// Image positions (normalized x, y) of the target points, interleaved
    /// x0, y0, x1, y1… (2k) and their Jacobian with respect to q (2k × n).
    pub points: &'a [f64],
    pub j_points: MatRef<'a, f64>,
}

/// The robot at this tick.
#[derive(Clone, Copy)]
pub struct RobotState<'a> {
    /// Joint positions (n).
    pub q: &'a [f64],
    pub q_min: &'a [f64],
    pub q_max: &'a [f64],
    /// Robot Jacobian eJe (6 × n), for the singularity cost.
    pub e_j_e: MatRef<'a, f64>,
}

/// Everything a law reads in one tick.
#[derive(Clone, Copy)]
pub struct TickInput<'a> {
    /// Time since the start of the run, s.
    pub time_s: f64,
    /// Control period, s.
    pub dt_s: f64,
    pub task: Task<'a>,
    pub robot: RobotState<'a>,
    pub constraints: Constraints<'a>,
    pub occluder: Option<OccluderView<'a>>,
}

/// What a law reports about its step, beside the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickReport {
    /// ‖e‖ of the main task.
    pub error_norm: f64,
    /// Gain λ used (1/s).
    pub lambda: f64,
    /// Secondary cost value, NaN when the law has none.
    pub secondary_cost: f64,
    /// Rank of the main task Jacobian.
    pub task_rank: u32,
    /// Rank of the projector onto the free space (n − rank for GPM).
    pub projector_rank: u32,
    /// Number of constraints with a non-zero weight.
    pub active_constraints: u32,
    /// Local-minimum escape factor α (1 when unused).
    pub alpha: f64,
}

impl TickReport {
    pub const fn empty() -> Self {
        Self {
            error_norm: 0.0,
            lambda: 0.0,
            secondary_cost: f64::NAN,
            task_rank: 0,
            projector_rank: 0,
            active_constraints: 0,
            alpha: 1.0,
        }
    }
}

/// Why a law produced no command (the loop then commands zero velocity).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LawError {
    #[error("input dimensions exceed the sizes the law was built for")]
    Dimensions,
    #[error("non-finite value in the law's input")]
    NonFinite,
    #[error("the SVD did not converge")]
    Svd,
}

/// A control scheme. `compute` writes n joint velocities into `dq`.
pub trait ControlLaw: Send {
    /// Name as the client uses it (`classic`, `gpm`…).
    fn name(&self) -> &'static str;
    /// The law's parameters (values, defaults, ranges).
    fn params(&self) -> &ParamTable;
    fn params_mut(&mut self) -> &mut ParamTable;
    /// One control step. Never allocates, never panics.
    fn compute(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError>;
    /// Constraint weights of the last step (empty for projection schemes).
    fn weights(&self) -> &[f64] {
        &[]
    }
    /// Forget internal state (filters, α) when the law is switched in.
    fn reset(&mut self) {}
}

/// ‖v‖₂.
pub fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Checks the shapes and finiteness of a tick's input against `dims`.
pub fn check_input(input: &TickInput, dims: &Dims) -> Result<(), LawError> {
    let n = input.robot.q.len();
    let m = input.task.e.len();
    let t = &input.task;
    let shapes_ok = n <= dims.dof
        && m <= dims.max_task
        && t.j.nrows() == m
        && t.j.ncols() == n
        && t.j_desired.nrows() == m
        && t.j_desired.ncols() == n
        && input.robot.q_min.len() == n
        && input.robot.q_max.len() == n
        && input.constraints.s.len() <= dims.max_constraints
        && input.constraints.j.nrows() == input.constraints.s.len()
        && (input.constraints.s.is_empty() || input.constraints.j.ncols() == n);
    if !shapes_ok {
        return Err(LawError::Dimensions);
    }
    let finite =
        all_finite(t.e) && mat_finite(t.j) && mat_finite(t.j_desired) && all_finite(input.robot.q);
    if !finite {
        return Err(LawError::NonFinite);
    }
    Ok(())
}

/// Every entry is finite: x · 0 is ±0 for finite x and NaN otherwise, and
/// eight branch-free partial sums vectorize (one pass, no early exit).
pub fn all_finite(v: &[f64]) -> bool {
    let mut probe = [0.0_f64; 8];
    let mut chunks = v.chunks_exact(8);
    for c in &mut chunks {
        for k in 0..8 {
            probe[k] += c[k] * 0.0;
        }
    }
    for &x in chunks.remainder() {
        probe[0] += x * 0.0;
    }
    probe.iter().sum::<f64>() == 0.0
}

/// Every entry of a matrix is finite.
pub fn mat_finite(a: MatRef<'_, f64>) -> bool {
    (0..a.ncols()).all(|j| {
        let c = a.col(j);
        match c.try_as_col_major() {
            Some(c) => all_finite(c.as_slice()),
            None => (0..a.nrows()).all(|i| c[i].is_finite()),
        }
    })
}
