//! `gpm`: the gradient projection method of Marchand, Chaumette & Rizzo 1996
//! (task function approach), avoiding joint limits and kinematic singularities
//! with the redundancy left by the visual task:
//!
//! e = W⁺e₁ + (I − W⁺W) g (eq. 5),
//! q̇ = −λ e − (I − W⁺W) ∂g/∂t (eq. 6, with ∂ê₁/∂t = 0: static target),
//!
//! so q̇ = −λ (W⁺e₁ + (I − W⁺W) g) for every cost but the velocity
//! specification, whose gradient moves with time (eq. 14).
//!
//! | symbol | meaning |
//! |---|---|
//! | e₁ | visual task error (`Task::e`) |
//! | W | task Jacobian (m × n), L_s chosen by `interaction` (current / desired / mean) |
//! | I − W⁺W | projector onto the null space of W (rank n − rank W) |
//! | g = ∂h_s/∂q | gradient of the secondary cost h_s (`costs`) |
//! | λ | gain (1/s) |
//! | β, α, ρ | joint-limit cost amplitude, trajectory decay, threshold fraction (eq. 8–18) |
//! | K, ε | weight and determinant saturation of the singularity cost (eq. 21–22) |
//!
//! Costs (`cost`): `position` (eq. 7–9), `velocity` (eq. 10–14), `thresholds`
//! (eq. 15–18), `singularity` (K h_sing, eq. 19–21), `global`
//! (h_joint + K h_sing, eq. 22, with h_joint chosen by `joint_cost`).
//!
//! The singularity cost needs ∂det(eJe)/∂q, which one Jacobian does not
//! carry: the law holds a robot model (`with_robot`, default the Viper s850)
//! and differentiates det(eJe(q)) by central differences on the stack. The
//! velocity specification starts its reference trajectory q*(t) at the q and
//! time of the first step after construction or `reset`.

use super::classic::{select_jacobian, InteractionSource};
use super::costs;
use super::linalg::Svd;
use super::{
    check_input, norm, ControlLaw, Dims, LawError, ParamSpec, ParamTable, TickInput, TickReport,
    MAX_DOF,
};
use faer::{Mat, MatRef};
use kinematics::{Robot, Viper850};
use std::sync::Arc;

pub const NAME: &str = "gpm";

/// The secondary cost h_s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GpmCost {
    /// Joint-limit avoidance by position specification (eq. 7–9).
    Position,
    /// Joint-limit avoidance by velocity specification (eq. 10–14).
    Velocity,
    /// Joint-limit avoidance with activation thresholds (eq. 15–18).
    Thresholds,
    /// Kinematic singularity avoidance, K h_sing (eq. 19–21).
    Singularity,
    /// h_joint + K h_sing (eq. 22).
    Global,
}

impl GpmCost {
    pub const CHOICES: &'static [&'static str] = &[
        "position",
        "velocity",
        "thresholds",
        "singularity",
        "global",
    ];

    pub fn from_index(i: usize) -> Self {
        match i {
            0 => Self::Position,
            1 => Self::Velocity,
            3 => Self::Singularity,
            4 => Self::Global,
            _ => Self::Thresholds,
        }
    }
}

/// The joint-limit part h_joint of the global cost (eq. 22).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointCost {
    Position,
    Velocity,
    Thresholds,
}

impl JointCost {
    pub const CHOICES: &'static [&'static str] = &["position", "velocity", "thresholds"];

    pub fn from_index(i: usize) -> Self {
        match i {
            0 => Self::Position,
            1 => Self::Velocity,
            _ => Self::Thresholds,
        }
    }
}

const LAMBDA: usize = 0;
const INTERACTION: usize = 1;
const RCOND: usize = 2;
const COST: usize = 3;
const JOINT_COST: usize = 4;
const BETA: usize = 5;
const RHO: usize = 6;
const ALPHA: usize = 7;
const K: usize = 8;
const EPSILON: usize = 9;
const FD_STEP: usize = 10;

/// β of the paper's experiment (§4.1).
pub const DEFAULT_BETA: f64 = 0.4;
/// K of the paper's experiment (§4.1).
pub const DEFAULT_K: f64 = 0.0005;
/// Saturation of |det eJe| (eq. 21), m³. The Viper's |det| is about
/// 0.02–0.05 |sin q5| m³, so the band |det| < ε spans q5 within ~6–15° of
/// the wrist singularity, and K/ε² bounds the gradient's scale near it.
pub const DEFAULT_EPSILON: f64 = 5e-3;
/// ρ of the paper's experiment (10 % of each range).
pub const DEFAULT_RHO: f64 = 0.1;

const SPECS: &[ParamSpec] = &[
    ParamSpec::real(
        "lambda",
        "1/s",
        "gain λ of q̇ = −λ (W⁺e₁ + (I − W⁺W) g)",
        0.5,
        0.0,
        20.0,
    ),
    ParamSpec::choice(
        "interaction",
        "interaction matrix at the current features, the desired ones, or their mean",
        0,
        InteractionSource::CHOICES,
    ),
    ParamSpec::real(
        "rcond",
        "",
        "singular values below rcond·σ_max are treated as zero in W⁺",
        1e-6,
        1e-12,
        0.1,
    ),
    ParamSpec::choice(
        "cost",
        "secondary cost: position (eq. 8), velocity (eq. 12), thresholds (eq. 16), \
         singularity (K/det, eq. 19), global (h_joint + K/det, eq. 22)",
        2,
        GpmCost::CHOICES,
    ),
    ParamSpec::choice(
        "joint_cost",
        "joint-limit cost h_joint inside the global cost (eq. 22)",
        2,
        JointCost::CHOICES,
    ),
    ParamSpec::real(
        "beta",
        "",
        "amplitude β of the joint-limit costs (eq. 8, 12, 16)",
        DEFAULT_BETA,
        0.0,
        100.0,
    ),
    ParamSpec::real(
        "rho",
        "",
        "activation thresholds at ρ·range inside each limit (eq. 15), 0 < ρ < 1/2",
        DEFAULT_RHO,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "alpha",
        "rad/s",
        "decay α of the reference joint trajectory q̇* = −α (q* − q_end)/Δq (eq. 10)",
        1.0,
        0.0,
        100.0,
    ),
    ParamSpec::real(
        "K",
        "",
        "weight K of the singularity cost 1/det(eJe) (eq. 22)",
        DEFAULT_K,
        0.0,
        1.0,
    ),
    ParamSpec::real(
        "epsilon",
        "m³",
        "saturation ε of |det eJe| (eq. 21); the Viper's |det| is 0.02–0.05·|sin q5| m³",
        DEFAULT_EPSILON,
        1e-9,
        1.0,
    ),
    ParamSpec::real(
        "fd_step",
        "rad",
        "central-difference step of ∂det(eJe)/∂q on the robot model",
        1e-6,
        1e-9,
        1e-2,
    ),
];

/// The pieces of the last step, for telemetry and tests.
#[derive(Debug, Clone, Copy)]
pub struct GpmTerms<'a> {
    /// −λ W⁺e₁.
    pub primary: &'a [f64],
    /// −λ (I − W⁺W) g − (I − W⁺W) ∂g/∂t.
    pub secondary: &'a [f64],
    /// g = ∂h_s/∂q.
    pub gradient: &'a [f64],
    /// ∂g/∂t (zero but for the velocity specification).
    pub gradient_rate: &'a [f64],
    /// I − W⁺W (n × n).
    pub projector: MatRef<'a, f64>,
}

/// Start of the velocity specification's reference trajectory.
#[derive(Debug, Clone, Copy)]
struct TrajectoryStart {
    t0: f64,
    q0: [f64; MAX_DOF],
}

/// The gradient projection law with its preallocated workspace.
pub struct GpmLaw {
    params: ParamTable,
    dims: Dims,
    robot: Arc<dyn Robot>,
    svd: Svd,
    j_buf: Mat<f64>,
    projector: Mat<f64>,
    start: Option<TrajectoryStart>,
    g: [f64; MAX_DOF],
    dg_dt: [f64; MAX_DOF],
    g_part: [f64; MAX_DOF],
    dg_part: [f64; MAX_DOF],
    primary: [f64; MAX_DOF],
    secondary: [f64; MAX_DOF],
    n: usize,
}

impl GpmLaw {
    /// The law with every default and the Viper s850 as the robot model of
    /// the singularity cost.
    pub fn new(dims: Dims) -> Self {
        Self {
            params: ParamTable::new(SPECS),
            dims,
            robot: Arc::new(Viper850::default()),
            svd: Svd::new(dims.max_task, dims.dof),
            j_buf: Mat::zeros(dims.max_task.max(1), dims.dof.max(1)),
            projector: Mat::zeros(dims.dof.max(1), dims.dof.max(1)),
            start: None,
            g: [0.0; MAX_DOF],
            dg_dt: [0.0; MAX_DOF],
            g_part: [0.0; MAX_DOF],
            dg_part: [0.0; MAX_DOF],
            primary: [0.0; MAX_DOF],
            secondary: [0.0; MAX_DOF],
            n: 0,
        }
    }

    /// Replaces the robot model the singularity cost differentiates.
    pub fn with_robot(mut self, robot: Arc<dyn Robot>) -> Self {
        self.robot = robot;
        self
    }

    /// Allocates faer's per-thread buffers now (call on the loop's thread).
    pub fn warm_up(&mut self) {
        self.svd.warm_up();
    }

    /// Primary and secondary terms, gradient and projector of the last step.
    pub fn terms(&self) -> GpmTerms<'_> {
        GpmTerms {
            primary: &self.primary[..self.n],
            secondary: &self.secondary[..self.n],
            gradient: &self.g[..self.n],
            gradient_rate: &self.dg_dt[..self.n],
            projector: self.projector.as_ref().submatrix(0, 0, self.n, self.n),
        }
    }

    /// Adds the joint-limit cost `which` into g and ∂g/∂t; returns (h, active).
    fn add_joint_cost(
        &mut self,
        which: JointCost,
        input: &TickInput,
    ) -> Result<(f64, u32), LawError> {
        let r = &input.robot;
        let n = r.q.len();
        costs::check_limits(r.q_min, r.q_max)?;
        let beta = self.params.get(BETA);
        let (g, dg) = (&mut self.g_part[..n], &mut self.dg_part[..n]);
        dg.fill(0.0);
        let (h, active) = match which {
            JointCost::Position => (costs::position_cost(r.q, r.q_min, r.q_max, beta, g), 0),
            JointCost::Velocity => {
                let start = *self.start.get_or_insert_with(|| {
                    let mut q0 = [0.0; MAX_DOF];
                    q0[..n].copy_from_slice(r.q);
                    TrajectoryStart {
                        t0: input.time_s,
                        q0,
                    }
                });
                let t = input.time_s - start.t0;
                let alpha = self.params.get(ALPHA);
                let h = costs::velocity_cost(
                    r.q,
                    &start.q0[..n],
                    r.q_min,
                    r.q_max,
                    alpha,
                    beta,
                    t,
                    g,
                    dg,
                );
                (h, 0)
            }
            JointCost::Thresholds => {
                let c = costs::threshold_cost(r.q, r.q_min, r.q_max, self.params.get(RHO), beta, g);
                (c.value, c.active as u32)
            }
        };
        for i in 0..n {
            self.g[i] += self.g_part[i];
            self.dg_dt[i] += self.dg_part[i];
        }
        Ok((h, active))
    }

    /// Adds K h_sing into g; returns K h_sing.
    fn add_singularity_cost(&mut self, input: &TickInput) -> Result<f64, LawError> {
        let r = &input.robot;
        let n = r.q.len();
        let k = self.params.get(K);
        let h = costs::singularity_cost(
            self.robot.as_ref(),
            r.q,
            r.e_j_e,
            self.params.get(EPSILON),
            self.params.get(FD_STEP),
            &mut self.g_part[..n],
        )?;
        for i in 0..n {
            self.g[i] += k * self.g_part[i];
        }
        Ok(k * h)
    }
}

impl ControlLaw for GpmLaw {
    name_and_params!();

    fn compute(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        check_input(input, &self.dims)?;
        let n = input.robot.q.len();
        if n == 0 || n > MAX_DOF || dq.len() < n {
            return Err(LawError::Dimensions);
        }
        self.n = n;
        let lambda = self.params.get(LAMBDA);
        let rcond = self.params.get(RCOND);

        // g = ∂h_s/∂q and ∂g/∂t for the selected cost.
        self.g[..n].fill(0.0);
        self.dg_dt[..n].fill(0.0);
        let (h_s, active) = match GpmCost::from_index(self.params.choice(COST)) {
            GpmCost::Position => self.add_joint_cost(JointCost::Position, input)?,
            GpmCost::Velocity => self.add_joint_cost(JointCost::Velocity, input)?,
            GpmCost::Thresholds => self.add_joint_cost(JointCost::Thresholds, input)?,
            GpmCost::Singularity => (self.add_singularity_cost(input)?, 0),
            GpmCost::Global => {
                let which = JointCost::from_index(self.params.choice(JOINT_COST));
                let (h_joint, active) = self.add_joint_cost(which, input)?;
                (h_joint + self.add_singularity_cost(input)?, active) // eq. 22
            }
        };

        // W⁺e₁ and I − W⁺W from one SVD of W.
        let t = &input.task;
        let m = t.e.len();
        let source = InteractionSource::from_index(self.params.choice(INTERACTION));
        let w = select_jacobian(source, t.j, t.j_desired, &mut self.j_buf);
        let mut p = self.projector.as_mut().submatrix_mut(0, 0, n, n);
        let rank = if m == 0 {
            self.primary[..n].fill(0.0);
            for c in 0..n {
                for r in 0..n {
                    p[(r, c)] = if r == c { 1.0 } else { 0.0 };
                }
            }
            0
        } else {
            self.svd.decompose(w).map_err(|_| LawError::Svd)?;
            self.svd.solve(rcond, t.e, &mut self.primary[..n]);
            self.svd.null_projector_into(rcond, p.as_mut())
        };

        // eq. 5–6: q̇ = −λ W⁺e₁ − λ (I − W⁺W) g − (I − W⁺W) ∂g/∂t.
        let p = self.projector.as_ref().submatrix(0, 0, n, n);
        for r in 0..n {
            let mut pg = 0.0;
            let mut pdg = 0.0;
            for c in 0..n {
                pg += p[(r, c)] * self.g[c];
                pdg += p[(r, c)] * self.dg_dt[c];
            }
            self.primary[r] *= -lambda;
            self.secondary[r] = -lambda * pg - pdg;
            dq[r] = self.primary[r] + self.secondary[r];
        }
        dq[n..].fill(0.0);
        Ok(TickReport {
            error_norm: norm(t.e),
            lambda,
            secondary_cost: h_s,
            task_rank: rank as u32,
            projector_rank: (n - rank.min(n)) as u32,
            active_constraints: active,
            alpha: 1.0,
        })
    }

    /// Restarts the velocity specification's reference trajectory.
    fn reset(&mut self) {
        self.start = None;
    }
}

#[cfg(test)]
mod tests {
    use super::super::{ConstraintKind, Constraints, RobotState, Task};
    use super::*;
    use proptest::prelude::*;

    static KINDS: [ConstraintKind; 0] = [];

    #[allow(clippy::too_many_arguments)]
    fn input<'a>(
        time_s: f64,
        e: &'a [f64],
        j: MatRef<'a, f64>,
        q: &'a [f64],
        q_min: &'a [f64],
        q_max: &'a [f64],
        e_j_e: MatRef<'a, f64>,
    ) -> TickInput<'a> {
        TickInput {
            time_s,
            dt_s: 1e-3,
            task: Task {
                e,
                j,
                j_desired: j,
                px_per_unit: f64::NAN,
            },
            robot: RobotState {
                q,
                q_min,
                q_max,
                e_j_e,
            },
            constraints: Constraints {
                s: &[],
                lower: &[],
                upper: &[],
                kind: &KINDS,
                j: MatRef::from_row_major_slice(&[], 0, q.len()),
            },
            occluder: None,
        }
    }

    fn assert_all_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= tol,
                "{what}: component {i}: {x} vs {y} ({a:?} vs {b:?})"
            );
        }
    }

    fn no_e_j_e(n: usize) -> MatRef<'static, f64> {
        MatRef::from_row_major_slice(&[], 0, n)
    }

    /// W = [[1,0,0],[0,1,0]], e₁ = (1, 2), λ = 0.5, β = 0.4, position cost,
    /// limits q_min = (−1, −1, −1), q_max = (1, 1, 3): q_end = (0, 0, 1),
    /// Δq = (2, 2, 4); q = (0.5, 0, 3) → g = β (q − q_end)/Δq = (0.1, 0, 0.2).
    /// W⁺e₁ = (1, 2, 0), (I − W⁺W) g = (0, 0, 0.2), q̇ = −0.5 (1, 2, 0.2).
    /// h = β/2 Σ (q − q_end)²/Δq = 0.2 (0.125 + 0 + 1) = 0.225.
    #[test]
    fn gpm_equations_5_6_and_9_one_step_by_hand() {
        let w = Mat::<f64>::from_fn(2, 3, |r, c| if r == c { 1.0 } else { 0.0 });
        let e = [1.0, 2.0];
        let q = [0.5, 0.0, 3.0];
        let (lo, hi) = ([-1.0, -1.0, -1.0], [1.0, 1.0, 3.0]);
        let mut law = GpmLaw::new(Dims::default_6dof());
        law.params_mut()
            .set_choice("cost", "position")
            .expect("known choice");
        let mut dq = [9.0; 3];
        let rep = law
            .compute(
                &input(0.0, &e, w.as_ref(), &q, &lo, &hi, no_e_j_e(3)),
                &mut dq,
            )
            .expect("valid input");
        assert_all_close(
            &dq,
            &[-0.5, -1.0, -0.1],
            1e-12,
            "q̇ = −λ (W⁺e₁ + (I − W⁺W) g)",
        );
        assert_all_close(law.terms().gradient, &[0.1, 0.0, 0.2], 1e-15, "g (eq. 9)");
        assert_all_close(
            law.terms().secondary,
            &[0.0, 0.0, -0.1],
            1e-12,
            "projected secondary term",
        );
        assert!(
            (rep.secondary_cost - 0.225).abs() < 1e-12,
            "h_s = {}",
            rep.secondary_cost
        );
        assert_eq!(
            (rep.task_rank, rep.projector_rank),
            (2, 1),
            "rank 2, one redundant joint"
        );
        assert!((rep.error_norm - 5f64.sqrt()).abs() < 1e-12, "‖e₁‖ = √5");
        assert_eq!((rep.lambda, rep.alpha), (0.5, 1.0), "λ and α reported");
    }

    /// Thresholds with the paper's Table 1 joint 1: [−740, 750], ρ = 0.1,
    /// q = 740 → s = 139, g = 0.4·139/1490; one free joint (W on joint 2).
    #[test]
    fn gpm_equation_18_one_step_by_hand_with_activation_thresholds() {
        let w = Mat::<f64>::from_fn(1, 2, |_, c| if c == 1 { 2.0 } else { 0.0 });
        let e = [0.4];
        let q = [740.0, 0.0];
        let (lo, hi) = ([-740.0, -750.0], [750.0, 640.0]);
        let mut law = GpmLaw::new(Dims::default_6dof());
        let mut dq = [0.0; 2];
        let rep = law
            .compute(
                &input(0.0, &e, w.as_ref(), &q, &lo, &hi, no_e_j_e(2)),
                &mut dq,
            )
            .expect("valid input");
        let g1 = 0.4 * 139.0 / 1490.0;
        assert_all_close(&dq, &[-0.5 * g1, -0.5 * 0.2], 1e-12, "q̇ = (−λ g1, −λ e/2)");
        assert_eq!(rep.active_constraints, 1, "joint 1 beyond its threshold");
    }

    #[test]
    fn velocity_specification_starts_on_its_trajectory_and_feeds_its_rate_forward() {
        // No task rows: the whole motion is secondary, q̇ = −λ g − ∂g/∂t.
        let w = Mat::<f64>::zeros(0, 2);
        let e: [f64; 0] = [];
        let (lo, hi) = ([-1.0, -2.0], [1.0, 2.0]);
        let mut law = GpmLaw::new(Dims::default_6dof());
        law.params_mut()
            .set_choice("cost", "velocity")
            .expect("known choice");
        law.params_mut().set("alpha", 2.0).expect("in range");
        let q0 = [0.6, -1.0];
        let mut dq = [0.0; 2];
        let rep = law
            .compute(
                &input(5.0, &e, w.as_ref(), &q0, &lo, &hi, no_e_j_e(2)),
                &mut dq,
            )
            .expect("valid input");
        // At the start q = q*(0): g = 0, h = 0, ∂g/∂t = αβ (q0 − q_end)/Δq = 0.8 (0.3, −0.25).
        assert_eq!(rep.secondary_cost, 0.0, "h = 0 on the reference trajectory");
        assert_all_close(law.terms().gradient, &[0.0, 0.0], 1e-15, "g = 0 at t = 0");
        assert_all_close(
            law.terms().gradient_rate,
            &[0.24, -0.2],
            1e-12,
            "∂g/∂t = −β q̇*(0)",
        );
        assert_all_close(
            &dq,
            &[-0.24, 0.2],
            1e-12,
            "q̇ = −∂g/∂t = β q̇*: follows q*(t)",
        );
        // One second later, unmoved: q*(1) = q_end + (q0 − q_end) e^{−α/Δq}.
        law.compute(
            &input(6.0, &e, w.as_ref(), &q0, &lo, &hi, no_e_j_e(2)),
            &mut dq,
        )
        .expect("valid input");
        let q_star = [0.6 * (-1.0f64).exp(), -(-0.5f64).exp()];
        let g = [0.4 * (0.6 - q_star[0]), 0.4 * (-1.0 - q_star[1])];
        assert_all_close(
            law.terms().gradient,
            &g,
            1e-12,
            "g = β (q − q*(t)) (eq. 13)",
        );
        // reset restarts the trajectory at the current q and time.
        law.reset();
        law.compute(
            &input(9.0, &e, w.as_ref(), &q0, &lo, &hi, no_e_j_e(2)),
            &mut dq,
        )
        .expect("valid input");
        assert_all_close(
            law.terms().gradient,
            &[0.0, 0.0],
            1e-15,
            "after reset g = 0 again",
        );
    }

    fn viper_e_j_e(robot: &Viper850, q: &[f64; 6]) -> Mat<f64> {
        let mut qa = [0.0; MAX_DOF];
        qa[..6].copy_from_slice(q);
        let j = robot.e_j_e(&qa);
        Mat::from_fn(6, 6, |r, c| j[(r, c)])
    }

    #[test]
    fn global_cost_adds_k_times_the_singularity_cost_to_the_joint_cost() {
        let robot = Viper850::default();
        let q = [0.2, -1.0, 2.2, 0.3, 0.02, 0.1]; // close to the wrist singularity
        let lo: [f64; 6] = std::array::from_fn(|i| robot.q_min[i]);
        let hi: [f64; 6] = std::array::from_fn(|i| robot.q_max[i]);
        let e_j_e = viper_e_j_e(&robot, &q);
        let w = Mat::<f64>::from_fn(2, 6, |r, c| if r == c { 1.0 } else { 0.0 });
        let e = [0.1, -0.1];
        let mut law = GpmLaw::new(Dims::default_6dof());
        let mut dq = [0.0; 6];
        let run = |law: &mut GpmLaw, dq: &mut [f64; 6]| {
            law.compute(
                &input(0.0, &e, w.as_ref(), &q, &lo, &hi, e_j_e.as_ref()),
                dq,
            )
            .expect("valid input")
        };
        law.params_mut()
            .set_choice("cost", "thresholds")
            .expect("known choice");
        let h_joint = run(&mut law, &mut dq).secondary_cost;
        let g_joint: Vec<f64> = law.terms().gradient.to_vec();
        law.params_mut()
            .set_choice("cost", "singularity")
            .expect("known choice");
        let h_sing = run(&mut law, &mut dq).secondary_cost;
        let g_sing: Vec<f64> = law.terms().gradient.to_vec();
        law.params_mut()
            .set_choice("cost", "global")
            .expect("known choice");
        let h = run(&mut law, &mut dq).secondary_cost;
        let det = costs::jacobian_det(e_j_e.as_ref()).abs();
        assert!(
            (h_sing - DEFAULT_K / det.max(DEFAULT_EPSILON)).abs() < 1e-12,
            "K h_sing = K/|det|"
        );
        assert!(
            (h - (h_joint + h_sing)).abs() < 1e-12,
            "eq. 22: h = h_joint + K h_sing"
        );
        let sum: Vec<f64> = g_joint.iter().zip(&g_sing).map(|(a, b)| a + b).collect();
        assert_all_close(law.terms().gradient, &sum, 1e-12, "the gradients add");
        assert!(
            g_sing[4].abs() > 0.0,
            "the singularity gradient acts on q5: {g_sing:?}"
        );
    }

    #[test]
    fn singularity_cost_with_a_model_of_another_size_is_refused() {
        let w = Mat::<f64>::identity(1, 3);
        let e_j_e = Mat::<f64>::identity(6, 3);
        let (e, q, lo, hi) = ([0.1], [0.0; 3], [-1.0; 3], [1.0; 3]);
        let mut law = GpmLaw::new(Dims::default_6dof());
        law.params_mut()
            .set_choice("cost", "singularity")
            .expect("known choice");
        let mut dq = [0.0; 3];
        let out = law.compute(
            &input(0.0, &e, w.as_ref(), &q, &lo, &hi, e_j_e.as_ref()),
            &mut dq,
        );
        assert_eq!(
            out,
            Err(LawError::Dimensions),
            "the Viper model cannot serve a 3-joint robot"
        );
    }

    #[test]
    fn bad_inputs_are_refused_without_panicking() {
        let w = Mat::<f64>::identity(2, 3);
        let (e, q) = ([0.1, 0.2], [0.0; 3]);
        let mut law = GpmLaw::new(Dims::default_6dof());
        let mut dq = [0.0; 3];
        let inverted = law.compute(
            &input(0.0, &e, w.as_ref(), &q, &[1.0; 3], &[-1.0; 3], no_e_j_e(3)),
            &mut dq,
        );
        assert_eq!(
            inverted,
            Err(LawError::NonFinite),
            "q_max < q_min is refused"
        );
        let nan = [f64::NAN, 0.0];
        let out = law.compute(
            &input(
                0.0,
                &nan,
                w.as_ref(),
                &q,
                &[-1.0; 3],
                &[1.0; 3],
                no_e_j_e(3),
            ),
            &mut dq,
        );
        assert_eq!(out, Err(LawError::NonFinite), "NaN in e₁ is refused");
        let out = law.compute(
            &input(0.0, &e, w.as_ref(), &q, &[-1.0; 3], &[1.0; 3], no_e_j_e(3)),
            &mut dq[..2],
        );
        assert_eq!(
            out,
            Err(LawError::Dimensions),
            "a short command buffer is refused"
        );
    }

    /// Random m × 6 Jacobian of rank ≤ k, from a seed.
    fn random_jacobian(m: usize, k: usize, seed: u64) -> Mat<f64> {
        let mut state = seed | 1;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let b = Mat::<f64>::from_fn(m, k, |_, _| next());
        let c = Mat::<f64>::from_fn(k, 6, |_, _| next());
        &b * &c
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn gpm_secondary_term_leaves_the_task_velocity_unchanged(
            (m, k) in prop_oneof![(1usize..6).prop_map(|m| (m, m)), (6usize..12, 1usize..6)],
            seed in any::<u64>(),
            e in prop::collection::vec(-1.0f64..1.0, 12),
            q in prop::collection::vec(-0.99f64..0.99, 6),
            cost in 0usize..3,
            t in 0.0f64..3.0,
        ) {
            let w = random_jacobian(m, k.min(m), seed);
            let (lo, hi) = ([-1.0; 6], [1.0; 6]);
            let mut law = GpmLaw::new(Dims::default_6dof());
            law.params_mut().set("cost", cost as f64).expect("joint cost index");
            law.params_mut().set("rho", 0.3).expect("in range");
            let q0 = [0.0; 6];
            let mut dq = [0.0; 6];
            // Start the velocity specification at q0 = 0, then evaluate at q, t.
            law.compute(&input(0.0, &e[..m], w.as_ref(), &q0, &lo, &hi, no_e_j_e(6)), &mut dq).expect("valid");
            let rep = law.compute(&input(t, &e[..m], w.as_ref(), &q, &lo, &hi, no_e_j_e(6)), &mut dq).expect("valid");
            let terms = law.terms();
            let mut j_sec_max: f64 = 0.0;
            let mut diff_max: f64 = 0.0;
            for r in 0..m {
                let j_sec: f64 = (0..6).map(|c| w[(r, c)] * terms.secondary[c]).sum();
                let j_dq: f64 = (0..6).map(|c| w[(r, c)] * dq[c]).sum();
                let j_pri: f64 = (0..6).map(|c| w[(r, c)] * terms.primary[c]).sum();
                j_sec_max = j_sec_max.max(j_sec.abs());
                diff_max = diff_max.max((j_dq - j_pri).abs());
            }
            prop_assert!(j_sec_max < 1e-9, "‖W (I − W⁺W) g‖∞ = {j_sec_max}");
            prop_assert!(diff_max < 1e-9, "J q̇ = J q̇_primary, off by {diff_max}");
            prop_assert_eq!(rep.projector_rank, 6 - rep.task_rank, "n − rank free directions");
            let expected_rank = k.min(m) as u32;
            prop_assert_eq!(rep.task_rank, expected_rank, "rank of the random W");
        }
    }
}
