//! `fusion`: joint-limit avoidance by low-level fusion — O. Kermorgant and
//! F. Chaumette, "Avoiding joint limits with a low-level fusion scheme",
//! IROS 2011.
//!
//! The joint positions are added to the main task as extra features whose
//! weights rise from zero as a joint leaves its safe interval:
//! q̇ = −λ (HJ)⁺ H e (eq. 8), J = [J_s; D_q], e = [e_s; q − q*],
//! H = Diag(I_m, h_1 … h_n) (eq. 9), h_i = ξ(‖e_s‖) μ_i(q_i) h_i^opt
//! (eq. 10, 27), then α H̃ from the local-minimum escape (Algorithm 1).
//!
//! | code | paper | meaning |
//! |---|---|---|
//! | `j_s`, `e` | J_s, e_s | main task Jacobian (m × n) and error (m) |
//! | `n_s` | N_s = adj(J_sᵀ J_s) | eq. (14) at g = 0 |
//! | `qdot_s` | q̇_s = −N_s c, c = J_sᵀ e_s | main-task joint velocity up to λ/D (eq. 16) |
//! | `q_star` | q* | the safe bound the joint is beyond (eq. 6) |
//! | `mu` | μ_i | sigmoid activation (eq. 12) |
//! | `h_min` | h_i^min | weight stopping the joint at q^a (eq. 21) |
//! | `h_opt` | h_i^opt | close-to avoidance (eq. 24) or strict avoidance (eq. 25, h∞ eq. 26) |
//! | `xi` | ξ | progress parameter (eq. 27) |
//! | `alpha` | α | escape factor (Algorithm 1) |
//!
//! Choices made where the paper leaves room:
//! - h_min of each joint is computed as if it were the only unsafe joint
//!   (N_ii = N_s,ii, eq. 20–21); the paper offers no closed form for several.
//! - The end-effector velocity of Algorithm 1 is eJe times the joint
//!   velocity this law commands at this tick, computed with the α in
//!   effect (the velocity the robot is about to have: the listing measures
//!   it on the robot); α is then updated for the next tick.
//! - α⁺ and α⁻ are per reference iteration of T = 10 ms
//!   (`weights::ESCAPE_PERIOD_S`), scaled to the tick period dt of the
//!   input, so the escape runs at the same pace at 1 kHz and at 100 Hz; the
//!   listing's α ← α⁺ is read as α ← α⁺ α (the 2014 listing).
//! - Every weight is saturated at `h_max` and α at `alpha_max`, so HJ stays
//!   finite. Joints are read from `input.robot` (q, q_min, q_max); D_q = I.

use faer::Mat;

use super::linalg::DEFAULT_RCOND;
use super::params::{ParamSpec, ParamTable};
use super::weights::{
    activation, adjugate, check_constraints, check_twist_jacobian, end_effector_speed, h_infinity,
    h_min_fusion, progress, task_jacobian_into, ConstraintRows, Escape, EscapeGains, Side,
    StackedSolver, TaskRows, Zones, INTERACTION_CHOICES,
};
use super::{check_input, norm, ControlLaw, Dims, LawError, TickInput, TickReport};

/// Name as the client uses it.
pub const NAME: &str = "fusion";

/// Scale-factor strategies of §III-B: close-to avoidance (eq. 24) and strict
/// avoidance (eq. 25).
pub const STRATEGY_CHOICES: &[&str] = &["close", "strict"];
/// An on/off switch.
pub const SWITCH_CHOICES: &[&str] = &["off", "on"];

pub const DEFAULT_LAMBDA: f64 = 0.5;
/// ρ of eq. (5) and ρ_a of eq. (11) (the values of the 2014 joint experiment).
pub const DEFAULT_RHO: f64 = 0.1;
pub const DEFAULT_RHO_A: f64 = 0.05;
/// ε of eq. (24), the value of Fig. 2.
pub const DEFAULT_EPSILON: f64 = 0.2;
/// Saturation of every joint weight.
pub const DEFAULT_H_MAX: f64 = 100.0;
/// e_0, e_1 of eq. (27), in task-error units.
pub const DEFAULT_E_0: f64 = 0.005;
pub const DEFAULT_E_1: f64 = 0.05;
/// α⁺, α⁻ of Algorithm 1 (the values of the 2014 paper, §IV-A).
pub const DEFAULT_ALPHA_PLUS: f64 = 1.05;
pub const DEFAULT_ALPHA_MINUS: f64 = 0.99;
/// v_0 of Algorithm 1: end-effector speed (m/s and rad/s) under which the
/// robot counts as stopped. α grows only while the commanded speed is under
/// v_0, so the robot leaves a minimum at about that speed: 1 cm/s.
pub const DEFAULT_V_0: f64 = 1e-2;
pub const DEFAULT_ALPHA_MAX: f64 = 1e3;

/// Indices of the parameters in [`SPECS`].
pub mod param {
    pub const LAMBDA: usize = 0;
    pub const INTERACTION: usize = 1;
    pub const RHO: usize = 2;
    pub const RHO_A: usize = 3;
    pub const STRATEGY: usize = 4;
    pub const EPSILON: usize = 5;
    pub const H_MAX: usize = 6;
    pub const PROGRESS: usize = 7;
    pub const E_0: usize = 8;
    pub const E_1: usize = 9;
    pub const ESCAPE: usize = 10;
    pub const ALPHA_PLUS: usize = 11;
    pub const ALPHA_MINUS: usize = 12;
    pub const V_0: usize = 13;
    pub const ALPHA_MAX: usize = 14;
}

/// The parameters of `fusion`, in the order of [`param`].
pub const SPECS: &[ParamSpec] = &[
    ParamSpec::real(
        "lambda",
        "1/s",
        "control gain λ of eq. (8)",
        DEFAULT_LAMBDA,
        0.0,
        10.0,
    ),
    ParamSpec::choice(
        "interaction",
        "interaction matrix in J_s: current, desired or mean",
        0,
        INTERACTION_CHOICES,
    ),
    ParamSpec::real(
        "rho",
        "",
        "safe margin ρ of eq. (5), fraction of the joint range",
        DEFAULT_RHO,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "rho_a",
        "",
        "activation margin ρ_a < ρ of eq. (11); ρ/2 when not below ρ",
        DEFAULT_RHO_A,
        0.0,
        0.5,
    ),
    ParamSpec::choice(
        "strategy",
        "scale factor: close-to avoidance (24) or strict avoidance (25)",
        1,
        STRATEGY_CHOICES,
    ),
    ParamSpec::real(
        "epsilon",
        "",
        "ε of close-to avoidance, eq. (24)",
        DEFAULT_EPSILON,
        0.0,
        100.0,
    ),
    ParamSpec::real(
        "h_max",
        "",
        "saturation of every joint weight",
        DEFAULT_H_MAX,
        1.0,
        1e6,
    ),
    ParamSpec::choice(
        "progress",
        "fade the weights near completion with ξ(‖e_s‖), eq. (27)",
        1,
        SWITCH_CHOICES,
    ),
    ParamSpec::real(
        "e_0",
        "task units",
        "‖e_s‖ below which the joint weights are 0, eq. (27)",
        DEFAULT_E_0,
        0.0,
        1e3,
    ),
    ParamSpec::real(
        "e_1",
        "task units",
        "‖e_s‖ above which the joint weights are whole, eq. (27)",
        DEFAULT_E_1,
        0.0,
        1e3,
    ),
    ParamSpec::choice(
        "escape",
        "local-minimum escape of Algorithm 1",
        1,
        SWITCH_CHOICES,
    ),
    ParamSpec::real(
        "alpha_plus",
        "",
        "α⁺ > 1 of Algorithm 1: growth of α per 10 ms of stall",
        DEFAULT_ALPHA_PLUS,
        1.0,
        10.0,
    ),
    ParamSpec::real(
        "alpha_minus",
        "",
        "α⁻ < 1 of Algorithm 1: decay of α − 1 per 10 ms otherwise",
        DEFAULT_ALPHA_MINUS,
        0.0,
        1.0,
    ),
    ParamSpec::real(
        "v_0",
        "m/s",
        "end-effector speed v_0 of Algorithm 1",
        DEFAULT_V_0,
        0.0,
        10.0,
    ),
    ParamSpec::real(
        "alpha_max",
        "",
        "saturation of α",
        DEFAULT_ALPHA_MAX,
        1.0,
        1e9,
    ),
];

/// How the weight of one joint was made at the last step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTerm {
    /// Activation μ_i, eq. (12).
    pub mu: f64,
    /// Minimal weight h_i^min, eq. (21); 0 in configuration C2.
    pub h_min: f64,
    /// Scale factor h_i^opt, eq. (24) or (25).
    pub h_opt: f64,
    /// Progress ξ(‖e_s‖), eq. (27) (1 when off).
    pub xi: f64,
    /// ξ μ h^opt saturated at h_max, before α.
    pub h_base: f64,
    /// q_i* of eq. (6) (q_i itself in the safe interval).
    pub q_star: f64,
}

/// The `fusion` law with every buffer sized at construction.
pub struct FusionLaw {
    dims: Dims,
    params: ParamTable,
    j_s: Mat<f64>,
    jtj: Mat<f64>,
    n_s: Mat<f64>,
    d_q: Mat<f64>,
    c: Vec<f64>,
    qdot_s: Vec<f64>,
    e_q: Vec<f64>,
    terms: Vec<JointTerm>,
    h: Vec<f64>,
    n_last: usize,
    solver: StackedSolver,
    escape: Escape,
}

impl FusionLaw {
    pub fn new(dims: Dims) -> Self {
        let n = dims.dof.max(1);
        let m = dims.max_task.max(1);
        Self {
            dims,
            params: ParamTable::new(SPECS),
            j_s: Mat::zeros(m, n),
            jtj: Mat::zeros(n, n),
            n_s: Mat::zeros(n, n),
            d_q: Mat::identity(n, n),
            c: vec![0.0; n],
            qdot_s: vec![0.0; n],
            e_q: vec![0.0; n],
            terms: vec![JointTerm::default(); n],
            h: vec![0.0; n],
            n_last: 0,
            solver: StackedSolver::new(dims.max_task + dims.dof, n),
            escape: Escape::new(),
        }
    }

    /// Per-joint pieces of the last step (n entries).
    pub fn joint_terms(&self) -> &[JointTerm] {
        &self.terms[..self.n_last]
    }

    fn step(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        check_input(input, &self.dims)?;
        check_constraints(&input.constraints)?;
        let robot = &input.robot;
        let n = robot.q.len();
        if dq.len() < n {
            return Err(LawError::Dimensions);
        }
        if robot
            .q_min
            .iter()
            .chain(robot.q_max)
            .any(|v| !v.is_finite())
        {
            return Err(LawError::NonFinite);
        }
        if robot.q_min.iter().zip(robot.q_max).any(|(lo, up)| lo >= up) {
            return Err(LawError::Dimensions);
        }
        let p = &self.params;
        let escape_on = p.choice(param::ESCAPE) == 1;
        if escape_on {
            check_twist_jacobian(robot.e_j_e, n)?;
        }
        let lambda = p.get(param::LAMBDA);
        let (rho, rho_a) = (p.get(param::RHO), p.get(param::RHO_A));
        let strict = p.choice(param::STRATEGY) == 1;
        let epsilon = p.get(param::EPSILON);
        let h_max = p.get(param::H_MAX);
        let e = input.task.e;
        let m = e.len();
        let e_norm = norm(e);
        // ξ(‖e_s‖), eq. (27).
        let xi = if p.choice(param::PROGRESS) == 1 {
            progress(e_norm, p.get(param::E_0), p.get(param::E_1))
        } else {
            1.0
        };

        task_jacobian_into(
            &input.task,
            p.choice(param::INTERACTION),
            self.j_s.as_mut().submatrix_mut(0, 0, m, n),
        );
        let j_s = self.j_s.as_ref().submatrix(0, 0, m, n);
        // N_s = adj(J_sᵀ J_s) (eq. 14 at g = 0), c = J_sᵀ e_s, q̇_s = −N_s c (eq. 16).
        for a in 0..n {
            for b in 0..n {
                self.jtj[(a, b)] = (0..m).map(|r| j_s[(r, a)] * j_s[(r, b)]).sum();
            }
            self.c[a] = (0..m).map(|r| j_s[(r, a)] * e[r]).sum();
        }
        if !adjugate(
            self.jtj.as_ref().submatrix(0, 0, n, n),
            self.n_s.as_mut().submatrix_mut(0, 0, n, n),
        ) {
            return Err(LawError::Dimensions);
        }
        for i in 0..n {
            self.qdot_s[i] = -(0..n).map(|l| self.n_s[(i, l)] * self.c[l]).sum::<f64>();
        }

        let mut any_active = false;
        for i in 0..n {
            let q = robot.q[i];
            let z = Zones::new(robot.q_min[i], robot.q_max[i], rho, rho_a);
            // q* and q^a of the bound the joint is beyond (eq. 6, 11).
            let (q_star, q_a) = match z.side(q) {
                Side::Safe => {
                    self.terms[i] = JointTerm {
                        mu: 0.0,
                        h_min: 0.0,
                        h_opt: 0.0,
                        xi,
                        h_base: 0.0,
                        q_star: q,
                    };
                    self.e_q[i] = 0.0;
                    continue;
                }
                Side::Upper => (z.safe_upper, z.act_upper),
                Side::Lower => (z.safe_lower, z.act_lower),
            };
            self.e_q[i] = q - q_star;
            let mu = activation(q, &z);
            let h_min = h_min_fusion(self.qdot_s[i], self.n_s[(i, i)], q_a - q_star);
            let h_opt = if strict {
                // Strict avoidance, eq. (25) with h∞ of eq. (26).
                let h_inf = h_infinity(q, &z, h_max);
                if h_min > 0.0 {
                    (1.0 + h_inf) * h_min
                } else {
                    h_inf
                }
            } else if h_min > 0.0 {
                // Close-to avoidance, eq. (24).
                (1.0 + epsilon) * h_min
            } else {
                epsilon
            };
            // h_i = ξ μ_i h_i^opt, eq. (10) and (27) (0 where ξ μ_i = 0, even
            // for an unbounded h_opt).
            let h_base = if xi * mu > 0.0 {
                (xi * mu * h_opt).min(h_max)
            } else {
                0.0
            };
            any_active |= h_base > 0.0;
            self.terms[i] = JointTerm {
                mu,
                h_min,
                h_opt,
                xi,
                h_base,
                q_star,
            };
        }

        // Algorithm 1: the law is applied with α H̃, α from the previous
        // ticks (1 without escape).
        let alpha = self.escape.current(escape_on);
        for i in 0..n {
            self.h[i] = escape_weight(alpha, &self.terms[i], h_max);
        }

        // q̇ = −λ (HJ)⁺ H e, eq. (8).
        let rank = self
            .solver
            .solve(
                TaskRows { j: j_s, e, h: 1.0 },
                ConstraintRows {
                    j: self.d_q.as_ref().submatrix(0, 0, n, n),
                    e: &self.e_q[..n],
                    h: &self.h[..n],
                },
                DEFAULT_RCOND,
            )
            .map_err(|_| LawError::Svd)?;
        for (d, xk) in dq.iter_mut().zip(self.solver.x()) {
            *d = -lambda * xk;
        }
        if escape_on {
            // Stalled when ‖v_e‖ < v_0 while H̃ ≠ 0, v_e = eJe q̇ of the
            // command just computed (the velocity the robot is about to have).
            let stalled =
                any_active && end_effector_speed(robot.e_j_e, &dq[..n]) < p.get(param::V_0);
            let gains = EscapeGains::per_reference_period(
                p.get(param::ALPHA_PLUS),
                p.get(param::ALPHA_MINUS),
                p.get(param::ALPHA_MAX),
            );
            // α for the next tick.
            self.escape.update(stalled, input.dt_s, &gains);
        }
        self.n_last = n;
        Ok(TickReport {
            error_norm: e_norm,
            lambda,
            secondary_cost: f64::NAN,
            task_rank: rank as u32,
            projector_rank: 0,
            active_constraints: self.h[..n].iter().filter(|&&h| h > 0.0).count() as u32,
            alpha,
        })
    }
}

/// The weight of joint i under the escape factor α (Algorithm 1): the law
/// is applied with α H̃, H̃ = Diag(ξ μ_i h_i^opt) (eq. 10, 27), "the computed
/// joint weights are artificially increased by a multiplicative factor α"
/// (§III-C2); saturated at `h_max`.
///
/// A known limit of this form: in joint units μ (eq. 12) is almost a step
/// in the middle of [q^s, q^a] (for a 0.05 rad band it rises from 0.01 to
/// 0.99 within 3 % of the band), so α can push a joint back only to about
/// the middle of its band, where α multiplies μ ≈ 0.
pub fn escape_weight(alpha: f64, t: &JointTerm, h_max: f64) -> f64 {
    (alpha * t.h_base).min(h_max)
}

impl ControlLaw for FusionLaw {
    name_and_params!();

    fn compute(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        let out = self.step(input, dq);
        if out.is_err() {
            self.n_last = 0;
        }
        out
    }

    /// Joint weights h_i (after α) of the last step, in joint order.
    fn weights(&self) -> &[f64] {
        &self.h[..self.n_last]
    }

    fn reset(&mut self) {
        self.escape.reset();
        self.n_last = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_input::{close, per_tick, OwnedInput, DIMS};

    /// Two joints with limits [−1, 1], J_s = I₂ (m = n = 2), joint features as
    /// constraints, eJe = I₂.
    fn planar(e: [f64; 2], q: [f64; 2]) -> OwnedInput {
        OwnedInput::identity(&e, &q, -1.0, 1.0).with_joint_constraints()
    }

    /// ρ = 0.2, ρ_a = 0.1 on [−1, 1]: q^{s+} = 0.6, q^{a+} = 0.8; λ = 0.5,
    /// no progress parameter, no escape.
    fn law(strategy: &str) -> FusionLaw {
        let mut law = FusionLaw::new(DIMS);
        let p = law.params_mut();
        p.set("rho", 0.2).expect("in range");
        p.set("rho_a", 0.1).expect("in range");
        p.set_choice("strategy", strategy).expect("known strategy");
        p.set_choice("progress", "off").expect("switch");
        p.set_choice("escape", "off").expect("switch");
        law
    }

    #[test]
    fn equation_13_one_step_with_a_joint_in_its_activation_band_matches_the_hand_computation() {
        // q_1 = 0.7: μ = ½; main task e = (−0.1, 0) drives joint 1 up: q̇_s1 = 0.1, C1.
        // h_min = √(0.1 / (1 · 0.2)) = √0.5 (eq. 21); close-to: h_opt = 1.2 √0.5 (eq. 24);
        // h = 0.6 √0.5, g = 0.18; q̇ = −λ (JᵀH²J)⁻¹ JᵀH²e = −0.5 (−0.1 + 0.18·0.1)/1.18.
        let mut law = law("close");
        let sc = planar([-0.1, 0.0], [0.7, 0.0]);
        let mut dq = [0.0; 2];
        let rep = law.compute(&sc.input(), &mut dq).expect("valid input");
        let t = law.joint_terms()[0];
        assert!(close(t.mu, 0.5, 1e-12), "μ(0.7) = ½, got {}", t.mu);
        assert!(
            close(t.h_min, 0.5f64.sqrt(), 1e-12),
            "h_min = √0.5, got {}",
            t.h_min
        );
        assert!(
            close(t.h_opt, 1.2 * 0.5f64.sqrt(), 1e-12),
            "h_opt = (1 + ε) h_min, got {}",
            t.h_opt
        );
        assert!(
            close(law.weights()[0], 0.6 * 0.5f64.sqrt(), 1e-12),
            "h = μ h_opt"
        );
        assert_eq!(law.weights()[1], 0.0, "safe joint 2 has no weight");
        let want = -0.5 * (-0.1 + 0.18 * 0.1) / 1.18;
        assert!(close(dq[0], want, 1e-12), "q̇_1 = {want}, got {}", dq[0]);
        assert!(close(dq[1], 0.0, 1e-15), "q̇_2 = 0, got {}", dq[1]);
        assert_eq!(rep.active_constraints, 1, "one joint weighted");
        assert_eq!(rep.task_rank, 2, "rank of HJ");
        assert_eq!(rep.lambda, 0.5, "constant gain reported");
        assert_eq!(rep.alpha, 1.0, "no escape");
        assert!(close(rep.error_norm, 0.1, 1e-15), "‖e_s‖");
    }

    #[test]
    fn equation_21_minimal_weight_stops_the_joint_at_its_activation_bound() {
        // q_1 = q^{a+} = 0.8: μ = 1, h∞ = 0, strict h_opt = h_min: q̇_1 = 0 (eq. 20).
        let mut law = law("strict");
        let sc = planar([-0.1, 0.3], [0.8, 0.0]);
        let mut dq = [0.0; 2];
        law.compute(&sc.input(), &mut dq).expect("valid input");
        assert!(
            close(law.weights()[0], 0.5f64.sqrt(), 1e-12),
            "h = h_min = √0.5 at q^a"
        );
        assert!(dq[0].abs() < 1e-15, "joint 1 stops at q^a, q̇_1 = {}", dq[0]);
        assert!(
            close(dq[1], -0.15, 1e-15),
            "joint 2 follows the task: −λ e_2 = −0.15, got {}",
            dq[1]
        );
    }

    #[test]
    fn equation_25_strict_avoidance_pushes_back_a_joint_past_its_activation_bound() {
        // q_1 = 0.9: h∞ = (0.9 − 0.8)/(1 − 0.9) = 1 (eq. 26), h_opt = 2 h_min, g = 2;
        // q̇_1 = −0.5 (−0.1 + 2 · 0.3)/3.
        let mut law = law("strict");
        let sc = planar([-0.1, 0.0], [0.9, 0.0]);
        let mut dq = [0.0; 2];
        law.compute(&sc.input(), &mut dq).expect("valid input");
        assert!(
            close(law.joint_terms()[0].h_opt, 2.0 * 0.5f64.sqrt(), 1e-12),
            "h_opt = (1 + h∞) h_min"
        );
        let want = -0.5 * (-0.1 + 2.0 * 0.3) / 3.0;
        assert!(close(dq[0], want, 1e-12), "q̇_1 = {want}, got {}", dq[0]);
        assert!(dq[0] < 0.0, "the joint moves back from its upper limit");
    }

    #[test]
    fn equation_24_close_to_avoidance_weights_configuration_c2_with_epsilon() {
        // e = (0.2, 0): the main task moves joint 1 away from its upper limit (C2).
        let mut close_law = law("close");
        let mut strict_law = law("strict");
        let sc = planar([0.2, 0.0], [0.7, 0.0]);
        let mut dq = [0.0; 2];
        close_law
            .compute(&sc.input(), &mut dq)
            .expect("valid input");
        assert_eq!(close_law.joint_terms()[0].h_min, 0.0, "C2: h_min = 0");
        assert!(
            close(close_law.weights()[0], 0.1, 1e-12),
            "h = μ ε = 0.5 · 0.2"
        );
        let want = -0.5 * (0.2 + 0.01 * 0.1) / 1.01;
        assert!(close(dq[0], want, 1e-12), "q̇_1 = {want}, got {}", dq[0]);
        strict_law
            .compute(&sc.input(), &mut dq)
            .expect("valid input");
        assert_eq!(
            strict_law.weights()[0],
            0.0,
            "strict C2 before q^a: h = h∞ = 0"
        );
        assert!(
            close(dq[0], -0.1, 1e-15),
            "plain main task: −λ e_1, got {}",
            dq[0]
        );
    }

    #[test]
    fn lower_bounds_mirror_upper_bounds() {
        let mut law = law("close");
        let sc = planar([0.1, 0.0], [-0.7, 0.0]);
        let mut dq = [0.0; 2];
        law.compute(&sc.input(), &mut dq).expect("valid input");
        let want = -(-0.5 * (-0.1 + 0.18 * 0.1) / 1.18);
        assert!(
            close(dq[0], want, 1e-12),
            "mirror of the eq. 13 step: {want}, got {}",
            dq[0]
        );
        assert!(
            close(law.joint_terms()[0].q_star, -0.6, 1e-15),
            "q* = q^{{s−}} (eq. 6)"
        );
    }

    #[test]
    fn equation_27_progress_parameter_drops_the_joints_near_completion() {
        let mut law = law("strict");
        law.params_mut()
            .set_choice("progress", "on")
            .expect("switch");
        law.params_mut().set("e_0", 0.2).expect("in range");
        law.params_mut().set("e_1", 0.4).expect("in range");
        let sc = planar([-0.1, 0.0], [0.9, 0.0]);
        let mut dq = [0.0; 2];
        let rep = law.compute(&sc.input(), &mut dq).expect("valid input");
        assert_eq!(
            law.weights()[0],
            0.0,
            "‖e_s‖ ≤ e_0: ξ = 0, the unsafe joint is ignored"
        );
        assert_eq!(rep.active_constraints, 0, "nothing active");
        assert!(
            close(dq[0], 0.05, 1e-15),
            "plain main task −λ e_1, got {}",
            dq[0]
        );
        let far = planar([-0.3, 0.0], [0.9, 0.0]);
        law.compute(&far.input(), &mut dq).expect("valid input");
        let t = law.joint_terms()[0];
        assert!(
            close(t.xi, 0.5, 1e-12),
            "ξ = ½ halfway between e_0 and e_1, got {}",
            t.xi
        );
        assert!(
            close(t.h_base, 0.5 * t.mu * t.h_opt, 1e-12),
            "h = ξ μ h_opt"
        );
    }

    #[test]
    fn the_mean_interaction_choice_uses_half_the_sum_of_both_jacobians() {
        let mut law = law("strict");
        law.params_mut()
            .set_choice("interaction", "mean")
            .expect("known choice");
        let mut sc = planar([0.2, 0.4], [0.0, 0.0]);
        sc.j_desired = Mat::from_fn(2, 2, |i, j| if i == j { 3.0 } else { 0.0 });
        let mut dq = [0.0; 2];
        law.compute(&sc.input(), &mut dq).expect("valid input");
        assert!(
            close(dq[0], -0.5 * 0.2 / 2.0, 1e-15),
            "J = ½(I + 3I) = 2I: q̇ = −λ e/2, got {}",
            dq[0]
        );
        assert!(
            close(dq[1], -0.5 * 0.4 / 2.0, 1e-15),
            "second joint, got {}",
            dq[1]
        );
    }

    /// q in (q^{s+}, q^{a+}) where close-to avoidance balances the main task
    /// exactly, (1 + ε)² μ(q)² (q − q^{s+}) = q^{a+} − q^{s+} (eq. 20, 24):
    /// with J_s = I and e_1 < 0 the scheme is at rest with e_s ≠ 0.
    fn close_to_rest_position() -> f64 {
        let z = Zones::new(-1.0, 1.0, 0.2, 0.1);
        let f = |q: f64| 1.44 * activation(q, &z).powi(2) * (q - 0.6) - 0.2;
        let (mut lo, mut hi) = (0.6 + 1e-9, 0.8 - 1e-9);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn algorithm_1_raises_alpha_while_the_task_stalls_and_lowers_it_when_motion_resumes() {
        let mut law = law("close");
        law.params_mut().set_choice("escape", "on").expect("switch");
        let q_rest = close_to_rest_position();
        // Small error so the escape motion stays under v_0 for a while.
        let stuck = planar([-2e-5, 0.0], [q_rest, 0.0]);
        let mut dq = [0.0; 2];
        let first = law.compute(&stuck.input(), &mut dq).expect("valid input");
        assert_eq!(first.alpha, 1.0, "α = 1 until a stall has been seen");
        assert!(
            dq[0].abs() < 1e-16 && dq[1] == 0.0,
            "the scheme is at rest with e ≠ 0: {dq:?}"
        );
        assert!(first.active_constraints == 1, "and H̃ ≠ 0");
        let mut alpha = 1.0;
        for k in 1..=8 {
            let rep = law.compute(&stuck.input(), &mut dq).expect("valid input");
            alpha *= per_tick(DEFAULT_ALPHA_PLUS);
            assert!(
                close(rep.alpha, alpha, 1e-12),
                "tick {k} after the stall: α = α⁺^(k dt/T) = {alpha}, got {}",
                rep.alpha
            );
            assert!(
                dq[0] < 0.0,
                "α H̃ pushes the joint away from its limit, q̇_1 = {}",
                dq[0]
            );
            assert!(
                dq[0].abs() < DEFAULT_V_0,
                "still under v_0, so still stalled"
            );
        }
        let t = law.joint_terms()[0];
        assert!(
            close(
                law.weights()[0],
                escape_weight(alpha, &t, DEFAULT_H_MAX),
                1e-15
            ),
            "weights are α ξ μ h^opt"
        );
        assert!(
            close(law.weights()[0], alpha * t.h_base, 1e-15) && t.h_base > 0.0,
            "α scales the weight of the unsafe joint: {} vs α h = {}",
            law.weights()[0],
            alpha * t.h_base
        );
        // Motion resumes: joints safe, large error. The last stuck tick
        // raised α once more, for the next tick.
        let free = planar([0.3, 0.3], [0.0, 0.0]);
        let mut next = alpha * per_tick(DEFAULT_ALPHA_PLUS);
        for k in 1..=5 {
            let rep = law.compute(&free.input(), &mut dq).expect("valid input");
            assert!(
                close(rep.alpha, next, 1e-12),
                "tick {k} of motion: α = {next}, got {}",
                rep.alpha
            );
            let relaxed = 1.0 + per_tick(DEFAULT_ALPHA_MINUS) * (next - 1.0);
            assert!(relaxed < next, "α decreases back towards 1");
            next = relaxed;
        }
        law.reset();
        let rep = law.compute(&free.input(), &mut dq).expect("valid input");
        assert_eq!(rep.alpha, 1.0, "reset forgets α");
    }

    #[test]
    fn escape_weight_is_alpha_times_the_weight_saturated_and_zero_where_mu_is_zero() {
        // Range 1 rad, ρ = 0.1, ρ_a = 0.05: q^{s+} = 0.4, q^{a+} = 0.45.
        let z = Zones::new(-0.5, 0.5, 0.1, 0.05);
        let mu = activation(0.426, &z);
        assert!(mu > 0.5 && mu < 1.0, "μ(0.426) inside the band, got {mu}");
        let t = JointTerm {
            mu,
            h_min: 1.0,
            h_opt: 2.0,
            xi: 1.0,
            h_base: 2.0 * mu,
            q_star: 0.4,
        };
        assert_eq!(
            escape_weight(1.0, &t, DEFAULT_H_MAX),
            t.h_base,
            "α = 1: the weight of eq. (10)"
        );
        assert!(
            close(
                escape_weight(10.0, &t, DEFAULT_H_MAX),
                10.0 * t.h_base,
                1e-15
            ),
            "α H̃ (Algorithm 1)"
        );
        assert_eq!(
            escape_weight(1e9, &t, DEFAULT_H_MAX),
            DEFAULT_H_MAX,
            "saturated at h_max"
        );
        let at_safe = JointTerm {
            mu: 0.0,
            h_opt: f64::INFINITY,
            h_base: 0.0,
            ..t
        };
        assert_eq!(
            escape_weight(1000.0, &at_safe, DEFAULT_H_MAX),
            0.0,
            "still 0 where μ = 0 (continuity at the safe bound), even with h^opt = ∞"
        );
    }

    #[test]
    fn bad_input_is_refused_without_a_command() {
        let mut law = law("strict");
        let mut dq = [7.0; 2];
        let mut sc = planar([0.1, 0.1], [0.0, 0.0]);
        sc.q_min[0] = f64::NAN;
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::NonFinite),
            "non-finite limits"
        );
        let mut sc = planar([0.1, 0.1], [0.0, 0.0]);
        sc.q_min[1] = 1.0;
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::Dimensions),
            "q_min ≥ q_max"
        );
        let mut sc = planar([0.1, 0.1], [0.0, 0.0]);
        sc.j_c[(0, 1)] = f64::INFINITY;
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::NonFinite),
            "non-finite constraint Jacobian"
        );
        let sc = planar([0.1, f64::NAN], [0.0, 0.0]);
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::NonFinite),
            "non-finite task error"
        );
        let sc = planar([0.1, 0.1], [0.0, 0.0]);
        assert_eq!(
            law.compute(&sc.input(), &mut dq[..1]),
            Err(LawError::Dimensions),
            "dq too short"
        );
        assert_eq!(dq, [7.0; 2], "nothing written on refusal");
        assert!(law.weights().is_empty(), "no weights after a refused step");
    }
}
