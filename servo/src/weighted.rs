//! `weighted`: generic weighted constraints — O. Kermorgant and
//! F. Chaumette, "Dealing with constraints in sensor-based robot control",
//! IEEE T-RO 30(1), 2014.
//!
//! Every constrained feature (joint positions, eye-in-hand image u/v,
//! eye-to-hand marker u/v) is stacked under the main task with a weight
//! h_i = h_i^t + h_i^c (eq. 9), h_i^t = 0 for a pure constraint, and the law is
//! q̇ = −λ (HJ)⁺ H e (eq. 17), H = Diag(h^t I_m, α H_c) (Algorithm 1).
//!
//! | code | paper | meaning |
//! |---|---|---|
//! | `j_t`, `e` | J_s, e of the main task | m × n, m |
//! | `h_t` | h^t | main-task weight (eq. 9–10) |
//! | `zones` | s^±, s^{s±}, s^{a±} | limits, safe (eq. 11), activation (eq. 41) |
//! | `s_star` | s* | reference of a constraint: middle of [s⁻, s⁺] |
//! | `a` | A = adj(J_tᵀ H_t² J_t) | eq. (34) |
//! | `c_i`, `a_i` | c_i, a_i | eq. (39) |
//! | `h_min` | h_i^min | minimal weight for one active constraint (eq. 42) |
//! | `mu` | μ_i | injection sigmoid (eq. 44) |
//! | `xi` | ξ(‖e_t‖) | progress parameter (eq. 49) |
//! | `alpha` | α | local-minimum escape (Algorithm 1, eq. 46) |
//! | `lambda` | λ(‖H‖) | adaptive gain (eq. 50) |
//!
//! Two weightings, chosen per constraint kind:
//! - `generic`: h^c of eq. (12) on the safe interval (the paper's choice for
//!   both visibility constraints, §V-B, V-C);
//! - `minimal`: μ h_min (eq. 43) in the activation band, plus the generic
//!   weight measured from the activation bound past it (§III-C5, Fig. 6: the
//!   weight is minimal in [s^{a−}, s^{a+}] and still grows without bound
//!   outside, and stays continuous at s^a). The paper's choice for joints (§V-D).
//!
//! Choices made where the paper leaves room:
//! - s* of a constraint is the middle of its limits. The paper uses the value
//!   at the desired pose, which the daemon does not know; the middle meets the
//!   paper's assumption that s* lies in the confidence interval (§III-C1).
//! - h_min of each constraint is computed against the main task only (the
//!   one-constraint case of §III-C; several constraints have no closed form).
//! - ‖H‖ in eq. (50) is the Euclidean norm of the constraint weights α H_c,
//!   so that λ = λ₀ when no constraint is active ("λ₀ is the gain for very
//!   small weights", §IV-C); `lambda` is λ₀ in adaptive mode.
//! - Algorithm 1 tests eq. (46) on the velocity actually commanded,
//!   v_e = eJe q̇ with q̇ from eq. (17) with Diag(α H_c, H_t), and updates α
//!   for the next tick. The listing computes v_e with α = 1, but while α > 1
//!   the robot settles where the α-weighted law is at rest, where the α = 1
//!   velocity is not small: α would relax, the robot return, α rise again,
//!   and α would only oscillate near 1. ‖H(s − s*)‖ is taken with α = 1.
//!   A stall counts only while some constraint is active (H_c ≠ 0, the 2011
//!   listing's test): α scales nothing else, and must not grow while no
//!   constraint is active.
//! - α⁺ and α⁻ are per reference iteration of T = 10 ms
//!   ([`ESCAPE_PERIOD_S`](super::weights::ESCAPE_PERIOD_S)), scaled to the tick period dt of the input, so the
//!   escape runs at the same pace at 1 kHz and at 100 Hz.
//! - Weights are saturated at `h_max`, α at `alpha_max`, so HJ stays finite.

use faer::Mat;

use super::linalg::DEFAULT_RCOND;
use super::params::{ParamSpec, ParamTable};
use super::weights::{
    activation, adaptive_gain, adjugate, check_constraints, check_twist_jacobian,
    end_effector_speed, generic_weight, h_infinity, h_min_weighted, progress, task_jacobian_into,
    ConstraintRows, Escape, EscapeGains, Side, StackedSolver, TaskRows, Zones, INTERACTION_CHOICES,
};
use super::{check_input, norm, ConstraintKind, ControlLaw, Dims, LawError, TickInput, TickReport};

/// Name as the client uses it.
pub const NAME: &str = "weighted";

/// Gain: constant λ or adaptive λ(‖H‖) of eq. (50).
pub const GAIN_CHOICES: &[&str] = &["constant", "adaptive"];
/// Weighting of one constraint kind: generic h^c (eq. 12) or minimal (eq. 42–43).
pub const WEIGHTING_CHOICES: &[&str] = &["generic", "minimal"];
/// Which constraints the progress parameter ξ (eq. 49) fades.
pub const PROGRESS_CHOICES: &[&str] = &["off", "joints", "all"];
/// An on/off switch.
pub const SWITCH_CHOICES: &[&str] = &["off", "on"];

/// λ₀ (and the constant gain), λ∞, λ₀′ of §IV-C.
pub const DEFAULT_LAMBDA: f64 = 1.0;
pub const DEFAULT_LAMBDA_INF: f64 = 0.1;
pub const DEFAULT_LAMBDA_0_PRIME: f64 = 0.5;
/// ρ = 10 %, ρ_a = 5 % for the joints (§V-D).
pub const DEFAULT_RHO_JOINT: f64 = 0.1;
pub const DEFAULT_RHO_A_JOINT: f64 = 0.05;
/// ρ = 5 % for the image bounds (§V-B), for both cameras.
pub const DEFAULT_RHO_IMAGE: f64 = 0.05;
pub const DEFAULT_RHO_A_IMAGE: f64 = 0.025;
/// Saturation of every constraint weight (the paper's weights peak near 25).
pub const DEFAULT_H_MAX: f64 = 100.0;
/// e_0, e_1 of eq. (49), in task-error units.
pub const DEFAULT_E_0: f64 = 0.005;
pub const DEFAULT_E_1: f64 = 0.05;
/// α⁺ = 1.05, α⁻ = 0.99 (§IV-A), per [`ESCAPE_PERIOD_S`](super::weights::ESCAPE_PERIOD_S) = 10 ms.
pub const DEFAULT_ALPHA_PLUS: f64 = 1.05;
pub const DEFAULT_ALPHA_MINUS: f64 = 0.99;
/// v_ε (m/s and rad/s) and e_ε (task units) of eq. (46). α grows only while
/// the commanded speed is under v_ε, so the robot leaves a minimum at about
/// that speed: 1 cm/s, not the paper's unstated "almost null".
pub const DEFAULT_V_EPSILON: f64 = 1e-2;
pub const DEFAULT_E_EPSILON: f64 = 1e-2;
pub const DEFAULT_ALPHA_MAX: f64 = 1e3;

/// Indices of the parameters in [`SPECS`].
pub mod param {
    pub const LAMBDA: usize = 0;
    pub const GAIN: usize = 1;
    pub const LAMBDA_INF: usize = 2;
    pub const LAMBDA_0_PRIME: usize = 3;
    pub const INTERACTION: usize = 4;
    pub const H_T: usize = 5;
    pub const RHO_JOINT: usize = 6;
    pub const RHO_A_JOINT: usize = 7;
    pub const RHO_EYE_IN_HAND: usize = 8;
    pub const RHO_A_EYE_IN_HAND: usize = 9;
    pub const RHO_EYE_TO_HAND: usize = 10;
    pub const RHO_A_EYE_TO_HAND: usize = 11;
    pub const WEIGHTING_JOINT: usize = 12;
    pub const WEIGHTING_EYE_IN_HAND: usize = 13;
    pub const WEIGHTING_EYE_TO_HAND: usize = 14;
    pub const H_MAX: usize = 15;
    pub const PROGRESS: usize = 16;
    pub const E_0: usize = 17;
    pub const E_1: usize = 18;
    pub const ESCAPE: usize = 19;
    pub const ALPHA_PLUS: usize = 20;
    pub const ALPHA_MINUS: usize = 21;
    pub const V_EPSILON: usize = 22;
    pub const E_EPSILON: usize = 23;
    pub const ALPHA_MAX: usize = 24;
}

/// The parameters of `weighted`, in the order of [`param`].
pub const SPECS: &[ParamSpec] = &[
    ParamSpec::real(
        "lambda",
        "1/s",
        "gain λ of eq. (17); λ₀ = λ(0) of eq. (50) when adaptive",
        DEFAULT_LAMBDA,
        0.0,
        10.0,
    ),
    ParamSpec::choice(
        "gain",
        "constant λ or adaptive λ(‖H‖) of eq. (50)",
        1,
        GAIN_CHOICES,
    ),
    ParamSpec::real(
        "lambda_inf",
        "1/s",
        "λ∞ of eq. (50), gain for huge weights",
        DEFAULT_LAMBDA_INF,
        0.0,
        10.0,
    ),
    ParamSpec::real(
        "lambda_0_prime",
        "1/s",
        "λ₀′ of eq. (50), −slope at ‖H‖ = 0",
        DEFAULT_LAMBDA_0_PRIME,
        0.0,
        100.0,
    ),
    ParamSpec::choice(
        "interaction",
        "interaction matrix in J_s: current, desired or mean",
        0,
        INTERACTION_CHOICES,
    ),
    ParamSpec::real(
        "h_t",
        "",
        "main-task weight h^t of eq. (9)",
        1.0,
        0.0,
        100.0,
    ),
    ParamSpec::real(
        "rho_joint",
        "",
        "safe margin ρ of eq. (11) for joints",
        DEFAULT_RHO_JOINT,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "rho_a_joint",
        "",
        "activation margin ρ_a < ρ of eq. (41) for joints",
        DEFAULT_RHO_A_JOINT,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "rho_eye_in_hand",
        "",
        "safe margin ρ for eye-in-hand image u, v",
        DEFAULT_RHO_IMAGE,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "rho_a_eye_in_hand",
        "",
        "activation margin ρ_a for eye-in-hand u, v",
        DEFAULT_RHO_A_IMAGE,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "rho_eye_to_hand",
        "",
        "safe margin ρ for eye-to-hand marker u, v",
        DEFAULT_RHO_IMAGE,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "rho_a_eye_to_hand",
        "",
        "activation margin ρ_a for eye-to-hand u, v",
        DEFAULT_RHO_A_IMAGE,
        0.0,
        0.5,
    ),
    ParamSpec::choice(
        "weighting_joint",
        "joint weights: generic (12) or minimal (42–43)",
        1,
        WEIGHTING_CHOICES,
    ),
    ParamSpec::choice(
        "weighting_eye_in_hand",
        "eye-in-hand weights: generic or minimal",
        0,
        WEIGHTING_CHOICES,
    ),
    ParamSpec::choice(
        "weighting_eye_to_hand",
        "eye-to-hand weights: generic or minimal",
        0,
        WEIGHTING_CHOICES,
    ),
    ParamSpec::real(
        "h_max",
        "",
        "saturation of every constraint weight",
        DEFAULT_H_MAX,
        1.0,
        1e6,
    ),
    ParamSpec::choice(
        "progress",
        "constraints faded by ξ(‖e_t‖) of eq. (49)",
        1,
        PROGRESS_CHOICES,
    ),
    ParamSpec::real(
        "e_0",
        "task units",
        "‖e_t‖ below which faded weights are 0, eq. (49)",
        DEFAULT_E_0,
        0.0,
        1e3,
    ),
    ParamSpec::real(
        "e_1",
        "task units",
        "‖e_t‖ above which faded weights are whole, eq. (49)",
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
        "v_epsilon",
        "m/s",
        "v_ε of eq. (46): end-effector speed of a local minimum",
        DEFAULT_V_EPSILON,
        0.0,
        10.0,
    ),
    ParamSpec::real(
        "e_epsilon",
        "task units",
        "e_ε of eq. (46): ‖H(s − s*)‖ of a local minimum",
        DEFAULT_E_EPSILON,
        0.0,
        1e3,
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

/// How the weight of one constraint was made at the last step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConstraintTerm {
    /// Injection μ_i, eq. (44) (0 under generic weighting).
    pub mu: f64,
    /// Minimal weight h_i^min, eq. (42) (0 under generic weighting or in C2).
    pub h_min: f64,
    /// Progress ξ(‖e_t‖), eq. (49) (1 when this kind is not faded).
    pub xi: f64,
    /// h_i^c after ξ and saturation, before α.
    pub h_base: f64,
    /// The reference s_i*: middle of [s⁻, s⁺].
    pub s_star: f64,
}

/// Per-kind settings read from the parameters.
#[derive(Clone, Copy)]
struct KindSettings {
    rho: f64,
    rho_a: f64,
    minimal: bool,
    faded: bool,
}

/// The `weighted` law with every buffer sized at construction.
pub struct WeightedLaw {
    dims: Dims,
    params: ParamTable,
    j_t: Mat<f64>,
    m_t: Mat<f64>,
    a: Mat<f64>,
    a_w: Vec<f64>,
    w: Vec<f64>,
    e_c: Vec<f64>,
    h_base: Vec<f64>,
    h: Vec<f64>,
    terms: Vec<ConstraintTerm>,
    p_last: usize,
    solver: StackedSolver,
    escape: Escape,
}

impl WeightedLaw {
    pub fn new(dims: Dims) -> Self {
        let n = dims.dof.max(1);
        let m = dims.max_task.max(1);
        let p = dims.max_constraints.max(1);
        Self {
            dims,
            params: ParamTable::new(SPECS),
            j_t: Mat::zeros(m, n),
            m_t: Mat::zeros(n, n),
            a: Mat::zeros(n, n),
            a_w: vec![0.0; n],
            w: vec![0.0; n],
            e_c: vec![0.0; p],
            h_base: vec![0.0; p],
            h: vec![0.0; p],
            terms: vec![ConstraintTerm::default(); p],
            p_last: 0,
            solver: StackedSolver::new(dims.max_task + dims.max_constraints, n),
            escape: Escape::new(),
        }
    }

    /// Per-constraint pieces of the last step (p entries, constraint order).
    pub fn constraint_terms(&self) -> &[ConstraintTerm] {
        &self.terms[..self.p_last]
    }

    fn settings(&self, kind: ConstraintKind) -> KindSettings {
        let p = &self.params;
        let (rho, rho_a, weighting) = match kind {
            ConstraintKind::Joint => (param::RHO_JOINT, param::RHO_A_JOINT, param::WEIGHTING_JOINT),
            ConstraintKind::ImageEyeInHand => (
                param::RHO_EYE_IN_HAND,
                param::RHO_A_EYE_IN_HAND,
                param::WEIGHTING_EYE_IN_HAND,
            ),
            ConstraintKind::ImageEyeToHand => (
                param::RHO_EYE_TO_HAND,
                param::RHO_A_EYE_TO_HAND,
                param::WEIGHTING_EYE_TO_HAND,
            ),
        };
        let faded = match p.choice(param::PROGRESS) {
            2 => true,
            1 => kind == ConstraintKind::Joint,
            _ => false,
        };
        KindSettings {
            rho: p.get(rho),
            rho_a: p.get(rho_a),
            minimal: p.choice(weighting) == 1,
            faded,
        }
    }

    /// λ of eq. (17): constant, or eq. (50) of ‖α H_c‖.
    fn gain(&self, h_c: &[f64]) -> f64 {
        let p = &self.params;
        let lambda = p.get(param::LAMBDA);
        if p.choice(param::GAIN) == 1 {
            adaptive_gain(
                norm(h_c),
                lambda,
                p.get(param::LAMBDA_INF),
                p.get(param::LAMBDA_0_PRIME),
            )
        } else {
            lambda
        }
    }

    fn step(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        check_input(input, &self.dims)?;
        let cons = &input.constraints;
        check_constraints(cons)?;
        let n = input.robot.q.len();
        let p = cons.s.len();
        if dq.len() < n {
            return Err(LawError::Dimensions);
        }
        let escape_on = self.params.choice(param::ESCAPE) == 1;
        let e_j_e = input.robot.e_j_e;
        if escape_on {
            check_twist_jacobian(e_j_e, n)?;
        }
        let h_max = self.params.get(param::H_MAX);
        let h_t = self.params.get(param::H_T);
        let e = input.task.e;
        let m = e.len();
        let e_norm = norm(e);
        let xi = progress(
            e_norm,
            self.params.get(param::E_0),
            self.params.get(param::E_1),
        );

        task_jacobian_into(
            &input.task,
            self.params.choice(param::INTERACTION),
            self.j_t.as_mut().submatrix_mut(0, 0, m, n),
        );
        let j_t = self.j_t.as_ref().submatrix(0, 0, m, n);
        // A = adj(J_tᵀ H_t² J_t) (eq. 34 for the main task alone), w = J_tᵀ H_t² e_t,
        // so that c_i = −J_i A w and a_i = J_i A J_iᵀ e_i (eq. 39).
        let h_t2 = h_t * h_t;
        for a in 0..n {
            for b in 0..n {
                self.m_t[(a, b)] = h_t2 * (0..m).map(|r| j_t[(r, a)] * j_t[(r, b)]).sum::<f64>();
            }
            self.w[a] = h_t2 * (0..m).map(|r| j_t[(r, a)] * e[r]).sum::<f64>();
        }
        if !adjugate(
            self.m_t.as_ref().submatrix(0, 0, n, n),
            self.a.as_mut().submatrix_mut(0, 0, n, n),
        ) {
            return Err(LawError::Dimensions);
        }
        for k in 0..n {
            self.a_w[k] = (0..n).map(|l| self.a[(k, l)] * self.w[l]).sum();
        }

        for i in 0..p {
            let set = self.settings(cons.kind[i]);
            let s = cons.s[i];
            let z = Zones::new(cons.lower[i], cons.upper[i], set.rho, set.rho_a);
            let s_star = z.middle();
            let e_i = s - s_star;
            self.e_c[i] = e_i;
            let xi_i = if set.faded { xi } else { 1.0 };
            let (mu, h_min, h_c) = if !set.minimal {
                // Generic weighting, eq. (12).
                (0.0, 0.0, generic_weight(s, &z, h_max))
            } else if z.side(s) == Side::Safe {
                (0.0, 0.0, 0.0)
            } else {
                // Minimal weighting: c_i, a_i (eq. 39), h_min (eq. 42), μ h_min (eq. 43),
                // plus the generic weight past the activation bound (§III-C5).
                let j_i = |l: usize| cons.j[(i, l)];
                let (mut c_i, mut ja_j) = (0.0, 0.0);
                for k in 0..n {
                    // (J_i A)_k; A is symmetric.
                    let ja_k: f64 = (0..n).map(|l| j_i(l) * self.a[(l, k)]).sum();
                    c_i -= ja_k * self.w[k];
                    ja_j += ja_k * j_i(k);
                }
                let a_i = ja_j * e_i;
                let h_min = h_min_weighted(c_i, a_i);
                let mu = activation(s, &z);
                (
                    mu,
                    h_min,
                    (mu * h_min + h_infinity(s, &z, h_max)).min(h_max),
                )
            };
            // h_i = h_i^t + h_i^c with h_i^t = 0 (eq. 9), faded by ξ (eq. 49).
            let h_base = (xi_i * h_c).min(h_max);
            self.h_base[i] = h_base;
            self.terms[i] = ConstraintTerm {
                mu,
                h_min,
                xi: xi_i,
                h_base,
                s_star,
            };
        }

        // Algorithm 1: the law is applied with Diag(α H_c, H_t), α from the
        // previous ticks (1 without escape).
        let alpha = self.escape.current(escape_on);
        for i in 0..p {
            self.h[i] = (alpha * self.h_base[i]).min(h_max);
        }
        // Eq. (17).
        let rank = self
            .solver
            .solve(
                TaskRows { j: j_t, e, h: h_t },
                ConstraintRows {
                    j: cons.j,
                    e: &self.e_c[..p],
                    h: &self.h[..p],
                },
                DEFAULT_RCOND,
            )
            .map_err(|_| LawError::Svd)?;
        let lambda = self.gain(&self.h[..p]);
        for (d, x) in dq.iter_mut().zip(self.solver.x()) {
            *d = -lambda * x;
        }
        if escape_on {
            // ‖H(s − s*)‖ over the task and constraint rows, with the optimal
            // weights (α = 1) as in the listing.
            let he_sq = h_t2 * e_norm * e_norm
                + self.h_base[..p]
                    .iter()
                    .zip(&self.e_c[..p])
                    .map(|(h, e)| (h * e) * (h * e))
                    .sum::<f64>();
            let any_active = self.h_base[..p].iter().any(|&h| h > 0.0);
            // Local minimum, eq. (46), with some constraint active (H_c ≠ 0, as
            // in the 2011 listing: α only scales H_c, so it has nothing to do otherwise).
            // v_e = eJe q̇ of the command just computed, with the α in effect.
            let stalled = any_active
                && end_effector_speed(e_j_e, &dq[..n]) < self.params.get(param::V_EPSILON)
                && he_sq.sqrt() > self.params.get(param::E_EPSILON);
            let gains = EscapeGains::per_reference_period(
                self.params.get(param::ALPHA_PLUS),
                self.params.get(param::ALPHA_MINUS),
                self.params.get(param::ALPHA_MAX),
            );
            // α for the next tick.
            self.escape.update(stalled, input.dt_s, &gains);
        }
        self.p_last = p;
        Ok(TickReport {
            error_norm: e_norm,
            lambda,
            secondary_cost: f64::NAN,
            task_rank: rank as u32,
            projector_rank: 0,
            active_constraints: self.h[..p].iter().filter(|&&h| h > 0.0).count() as u32,
            alpha,
        })
    }
}

impl ControlLaw for WeightedLaw {
    name_and_params!();

    fn compute(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        let out = self.step(input, dq);
        if out.is_err() {
            self.p_last = 0;
        }
        out
    }

    /// Constraint weights h_i (after α) of the last step, in constraint order.
    fn weights(&self) -> &[f64] {
        &self.h[..self.p_last]
    }

    fn reset(&mut self) {
        self.escape.reset();
        self.p_last = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_input::{close, per_tick, OwnedInput, DIMS};

    /// The 2-D Cartesian robot of 2014 §III-C4: J_x = I₂, one constraint d
    /// with J_d = [1 0] on [0, 8] (middle d* = 4), robot at x0 = (0, 4).
    fn cartesian(e_x: [f64; 2], d: f64, kind: ConstraintKind) -> OwnedInput {
        OwnedInput::identity(&e_x, &[0.0, 4.0], -10.0, 10.0).with_constraint(
            kind,
            d,
            [0.0, 8.0],
            &[1.0, 0.0],
        )
    }

    /// Joint intervals with d^s = 3, d^a = 1 on [0, 8]; constant λ = 1, no
    /// progress parameter.
    fn law() -> WeightedLaw {
        let mut law = WeightedLaw::new(DIMS);
        let p = law.params_mut();
        p.set("rho_joint", 0.375).expect("in range");
        p.set("rho_a_joint", 0.125).expect("in range");
        p.set_choice("gain", "constant").expect("known choice");
        p.set_choice("progress", "off").expect("known choice");
        law
    }

    #[test]
    fn section_iii_c4_two_d_example_gives_h_min_one_and_weight_one_half() {
        // Desired x1 = (−2, 0): e_x = (2, 4), d = 2.
        let mut law = law();
        let sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        let mut dq = [0.0; 2];
        let rep = law.compute(&sc.input(), &mut dq).expect("valid input");
        let t = law.constraint_terms()[0];
        assert!(close(t.s_star, 4.0, 1e-15), "d* = 4");
        assert!(
            close(t.h_min, 1.0, 1e-12),
            "h_min = 1 (eq. 42), got {}",
            t.h_min
        );
        assert!(close(t.mu, 0.5, 1e-12), "μ(d = 2) = ½, got {}", t.mu);
        assert!(
            close(law.weights()[0], 0.5, 1e-12),
            "h = μ h_min = 0.5, got {}",
            law.weights()[0]
        );
        assert_eq!(rep.active_constraints, 1, "one active constraint");
        // Desired x2 = (2, 0): e_x = (−2, 4), c = 2, self-avoidance.
        let sc2 = cartesian([-2.0, 4.0], 2.0, ConstraintKind::Joint);
        let rep2 = law.compute(&sc2.input(), &mut dq).expect("valid input");
        assert_eq!(law.constraint_terms()[0].h_min, 0.0, "C2: h_min = 0");
        assert_eq!(
            law.weights()[0],
            0.0,
            "C2: null weight in the activation band"
        );
        assert_eq!(rep2.active_constraints, 0, "nothing active");
        assert!(
            close(dq[0], 2.0, 1e-12) && close(dq[1], -4.0, 1e-12),
            "plain q̇ = −e_x, got {dq:?}"
        );
    }

    #[test]
    fn equation_17_one_step_of_the_two_d_example_matches_the_hand_computation() {
        // H = Diag(1, 1, ½), J = [I₂; 1 0], e = (2, 4, −2):
        // JᵀH²J = diag(1.25, 1), JᵀH²e = (2 − 0.5, 4) → q̇ = −(1.2, 4).
        let mut law = law();
        let sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        let mut dq = [0.0; 2];
        let rep = law.compute(&sc.input(), &mut dq).expect("valid input");
        assert!(close(dq[0], -1.2, 1e-12), "q̇_x = −1.2, got {}", dq[0]);
        assert!(close(dq[1], -4.0, 1e-12), "q̇_y = −4, got {}", dq[1]);
        assert!(
            dq[0] < 0.0,
            "h < h_min: the robot still approaches the wall while d > d^a"
        );
        assert_eq!(rep.task_rank, 2, "rank of HJ");
        assert_eq!(rep.lambda, 1.0, "constant gain");
        assert_eq!(rep.alpha, 1.0, "no local minimum");
    }

    #[test]
    fn equation_40_the_minimal_weight_stops_the_feature_at_the_activation_bound() {
        // d = d^a = 1: μ = 1, h = h_min, ḋ = 0. e_d = −3, c = −2, h_min = √(2/3).
        let mut law = law();
        let sc = cartesian([2.0, 4.0], 1.0, ConstraintKind::Joint);
        let mut dq = [0.0; 2];
        law.compute(&sc.input(), &mut dq).expect("valid input");
        assert!(
            close(law.weights()[0], (2.0f64 / 3.0).sqrt(), 1e-12),
            "h = h_min = √(2/3)"
        );
        assert!(dq[0].abs() < 1e-14, "ḋ = J_d q̇ = 0 at d^a, got {}", dq[0]);
    }

    #[test]
    fn section_iii_c5_minimal_weighting_adds_the_generic_weight_past_the_activation_bound() {
        // d = 0.5 < d^a = 1: μ = 1, h_min = √(2/3.5), generic from d^a: (1 − 0.5)/(0.5 − 0) = 1.
        let mut law = law();
        let sc = cartesian([2.0, 4.0], 0.5, ConstraintKind::Joint);
        let mut dq = [0.0; 2];
        law.compute(&sc.input(), &mut dq).expect("valid input");
        let want = (2.0f64 / 3.5).sqrt() + 1.0;
        assert!(
            close(law.weights()[0], want, 1e-12),
            "h = h_min + h^c from s^a = {want}, got {}",
            law.weights()[0]
        );
        assert!(
            dq[0] > 0.0,
            "past d^a the robot moves back from the wall, q̇_x = {}",
            dq[0]
        );
    }

    #[test]
    fn equation_12_generic_weight_is_used_for_eye_in_hand_points() {
        // ρ = 5 % on [0, 8]: s^{s−} = 0.4; d = 0.2 → h^c = (0.4 − 0.2)/(0.2 − 0) = 1, e_d = −3.8.
        // JᵀH²J = diag(2, 1), JᵀH²e = (2 − 3.8, 4) → q̇ = −(−0.9, 4).
        let mut law = law();
        let sc = cartesian([2.0, 4.0], 0.2, ConstraintKind::ImageEyeInHand);
        let mut dq = [0.0; 2];
        law.compute(&sc.input(), &mut dq).expect("valid input");
        assert!(
            close(law.weights()[0], 1.0, 1e-12),
            "h^c = 1, got {}",
            law.weights()[0]
        );
        assert_eq!(
            law.constraint_terms()[0].h_min,
            0.0,
            "no minimal weight under generic weighting"
        );
        assert!(
            close(dq[0], 0.9, 1e-12) && close(dq[1], -4.0, 1e-12),
            "q̇ = (0.9, −4), got {dq:?}"
        );
        let safe = cartesian([2.0, 4.0], 0.5, ConstraintKind::ImageEyeToHand);
        law.compute(&safe.input(), &mut dq).expect("valid input");
        assert_eq!(
            law.weights()[0],
            0.0,
            "eye-to-hand point inside its 5 % margin: h^c = 0"
        );
    }

    #[test]
    fn equation_50_adaptive_gain_slows_the_same_step() {
        let mut law = law();
        law.params_mut()
            .set_choice("gain", "adaptive")
            .expect("known choice");
        let sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        let mut dq = [0.0; 2];
        let rep = law.compute(&sc.input(), &mut dq).expect("valid input");
        // ‖H_c‖ = 0.5: λ = 0.9 exp(−0.5 · 0.5/0.9) + 0.1.
        let lambda = 0.9 * (-0.25f64 / 0.9).exp() + 0.1;
        assert!(
            close(rep.lambda, lambda, 1e-15),
            "λ(‖H‖) = {lambda}, got {}",
            rep.lambda
        );
        assert!(
            close(dq[0], -1.2 * lambda, 1e-12) && close(dq[1], -4.0 * lambda, 1e-12),
            "q̇ = −λ (1.2, 4)"
        );
        let free = cartesian([2.0, 4.0], 4.0, ConstraintKind::Joint);
        let rep = law.compute(&free.input(), &mut dq).expect("valid input");
        assert_eq!(rep.lambda, 1.0, "no active constraint: λ = λ₀");
    }

    #[test]
    fn equation_49_progress_parameter_fades_joints_but_keeps_image_constraints() {
        let mut law = law();
        law.params_mut()
            .set_choice("progress", "joints")
            .expect("known choice");
        law.params_mut().set("e_0", 10.0).expect("in range");
        law.params_mut().set("e_1", 20.0).expect("in range");
        let mut dq = [0.0; 2];
        let joint = cartesian([2.0, 4.0], 0.5, ConstraintKind::Joint);
        law.compute(&joint.input(), &mut dq).expect("valid input");
        assert_eq!(law.weights()[0], 0.0, "‖e_t‖ ≤ e_0: joint weights are 0");
        let image = cartesian([2.0, 4.0], 0.2, ConstraintKind::ImageEyeInHand);
        law.compute(&image.input(), &mut dq).expect("valid input");
        assert!(
            close(law.weights()[0], 1.0, 1e-12),
            "visibility keeps its weight"
        );
        law.params_mut()
            .set_choice("progress", "all")
            .expect("known choice");
        law.compute(&image.input(), &mut dq).expect("valid input");
        assert_eq!(
            law.weights()[0],
            0.0,
            "progress = all fades the image constraint too"
        );
    }

    /// The eye-in-hand feature d = 7.8 near its upper limit 8 (generic weight
    /// h^c = 1), with the task error e_x = (−α² h² e_d, 0) that puts the
    /// α-weighted law at rest: H²e ∈ Ker Jᵀ for Diag(α h, 1, 1).
    fn stuck_at(alpha: f64) -> (OwnedInput, f64) {
        let z = Zones::new(0.0, 8.0, DEFAULT_RHO_IMAGE, DEFAULT_RHO_A_IMAGE);
        let d = 7.8;
        let h = generic_weight(d, &z, DEFAULT_H_MAX);
        let e_d = d - 4.0;
        let e_x = -alpha * alpha * h * h * e_d;
        (cartesian([e_x, 0.0], d, ConstraintKind::ImageEyeInHand), h)
    }

    #[test]
    fn algorithm_1_raises_alpha_at_a_local_minimum_and_lowers_it_when_progress_resumes() {
        let mut law = law();
        // A large v_ε, so that the escape motion of this fixed scene still
        // counts as a stall (|q̇| < 0.3 m/s for α < 1.3).
        law.params_mut().set("v_epsilon", 1.0).expect("in range");
        let (stuck, h) = stuck_at(1.0);
        let mut dq = [0.0; 2];
        let rep = law.compute(&stuck.input(), &mut dq).expect("valid input");
        assert_eq!(rep.alpha, 1.0, "α = 1 until a stall has been seen");
        assert!(
            dq.iter().all(|v| v.abs() < 1e-12),
            "the scheme is at rest with e ≠ 0: {dq:?}"
        );
        let mut alpha = 1.0;
        for k in 1..=10 {
            let rep = law.compute(&stuck.input(), &mut dq).expect("valid input");
            alpha *= per_tick(DEFAULT_ALPHA_PLUS);
            assert!(
                close(rep.alpha, alpha, 1e-12),
                "tick {k} after the stall: α = α⁺^(k dt/T) = {alpha}, got {}",
                rep.alpha
            );
            assert!(
                dq[0] < -1e-3,
                "α H_c drives the feature back from its limit, q̇_x = {}",
                dq[0]
            );
        }
        assert!(
            close(law.weights()[0], (alpha * h).min(DEFAULT_H_MAX), 1e-12),
            "weights are α h^c"
        );
        // The last stuck tick raised α once more, for the next tick.
        let mut next = alpha * per_tick(DEFAULT_ALPHA_PLUS);
        let moving = cartesian([0.5, 0.5], 4.0, ConstraintKind::ImageEyeInHand);
        for k in 1..=5 {
            let rep = law.compute(&moving.input(), &mut dq).expect("valid input");
            assert!(
                close(rep.alpha, next, 1e-12),
                "tick {k} of motion: α = {next}, got {}",
                rep.alpha
            );
            let relaxed = 1.0 + per_tick(DEFAULT_ALPHA_MINUS) * (next - 1.0);
            assert!(relaxed < next, "α decreases back to 1");
            next = relaxed;
        }
        law.reset();
        let rep = law.compute(&moving.input(), &mut dq).expect("valid input");
        assert_eq!(rep.alpha, 1.0, "reset forgets α");
    }

    #[test]
    fn algorithm_1_tests_the_stall_on_the_velocity_commanded_with_the_current_alpha() {
        // Build α up on the α = 1 minimum, then put the robot where the
        // α-weighted law is at rest: there the α = 1 velocity is large
        // (q̇_x ≈ −0.4 m/s), the commanded one is zero, and α must keep growing.
        let mut law = law();
        law.params_mut().set("v_epsilon", 1.0).expect("in range");
        let (stuck, _) = stuck_at(1.0);
        let mut dq = [0.0; 2];
        for _ in 0..50 {
            law.compute(&stuck.input(), &mut dq).expect("valid input");
        }
        law.params_mut()
            .set("v_epsilon", DEFAULT_V_EPSILON)
            .expect("in range");
        // α for the next tick.
        let next = law.escape.alpha();
        assert!(next > 1.2, "α has grown on the α = 1 minimum: {next}");
        let (rest, _) = stuck_at(next);
        let rep = law.compute(&rest.input(), &mut dq).expect("valid input");
        assert!(close(rep.alpha, next, 1e-12), "α in effect: {next}");
        assert!(
            dq.iter().all(|v| v.abs() < 1e-9),
            "the law is at rest with α H_c: {dq:?}"
        );
        let rep = law.compute(&rest.input(), &mut dq).expect("valid input");
        assert!(
            close(rep.alpha, next * per_tick(DEFAULT_ALPHA_PLUS), 1e-12),
            "the stall is seen on the commanded velocity: α keeps growing, {} → {}",
            next,
            rep.alpha
        );
    }

    #[test]
    fn algorithm_1_grows_alpha_at_the_same_pace_whatever_the_tick_period() {
        let (stuck, _) = stuck_at(1.0);
        let (mut fast, mut slow) = (law(), law());
        for l in [&mut fast, &mut slow] {
            l.params_mut().set("v_epsilon", 10.0).expect("in range");
        }
        let mut dq = [0.0; 2];
        // 50 ms: 50 ticks of 1 ms or 5 of 10 ms.
        for _ in 0..50 {
            fast.compute(&stuck.input(), &mut dq).expect("valid input");
        }
        let mut input = stuck.input();
        input.dt_s = 0.01;
        for _ in 0..5 {
            slow.compute(&input, &mut dq).expect("valid input");
        }
        let want = DEFAULT_ALPHA_PLUS.powi(5);
        for (name, l) in [("1 kHz", &fast), ("100 Hz", &slow)] {
            assert!(
                close(l.escape.alpha(), want, 1e-12),
                "{name}: α = α⁺^(50 ms / T) = {want} after 50 ms of stall, got {}",
                l.escape.alpha()
            );
        }
    }

    #[test]
    fn alpha_stays_one_when_the_task_stalls_with_no_active_constraint() {
        // J_t = [1 0; 1 0], e_t = (1, −1): J_tᵀ e_t = 0, a task local minimum, d safe.
        let mut law = law();
        let mut sc = cartesian([1.0, -1.0], 4.0, ConstraintKind::Joint);
        sc.j = Mat::from_fn(2, 2, |_, k| if k == 0 { 1.0 } else { 0.0 });
        let mut dq = [0.0; 2];
        for _ in 0..5 {
            let rep = law.compute(&sc.input(), &mut dq).expect("valid input");
            assert!(dq.iter().all(|v| v.abs() < 1e-15), "stalled: q̇ = {dq:?}");
            assert_eq!(
                rep.alpha, 1.0,
                "α only scales H_c, so it stays 1 with H_c = 0"
            );
            assert_eq!(rep.task_rank, 1, "rank-deficient HJ reported");
        }
    }

    /// Deterministic pseudo-random numbers in [−1, 1].
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    #[test]
    fn the_96_feature_case_of_section_v_d_runs_with_every_constraint_active() {
        // PBVS (6) + eye-in-hand 2 × 12 + eye-to-hand 2 × 30 + joints 6 = 96 features,
        // with every constraint near a limit, and the largest main task (96 rows).
        let dims = Dims::default_6dof();
        let mut law = WeightedLaw::new(dims);
        let mut st = 7u64;
        for m in [6, dims.max_task] {
            let p = 6 + 24 + 60;
            let kind: Vec<ConstraintKind> = (0..p)
                .map(|i| match i {
                    0..6 => ConstraintKind::Joint,
                    6..30 => ConstraintKind::ImageEyeInHand,
                    _ => ConstraintKind::ImageEyeToHand,
                })
                .collect();
            let j_c = Mat::from_fn(p, 6, |i, k| {
                if i < 6 {
                    if i == k {
                        1.0
                    } else {
                        0.0
                    }
                } else {
                    lcg(&mut st)
                }
            });
            let sc = OwnedInput {
                e: (0..m).map(|_| 0.1 * lcg(&mut st)).collect(),
                j: Mat::from_fn(m, 6, |_, _| lcg(&mut st)),
                j_desired: Mat::from_fn(m, 6, |_, _| lcg(&mut st)),
                q: vec![0.9; 6],
                q_min: vec![-1.0; 6],
                q_max: vec![1.0; 6],
                e_j_e: Mat::identity(6, 6),
                s: (0..p)
                    .map(|i| if i % 2 == 0 { 0.97 } else { 0.03 })
                    .collect(),
                lower: vec![0.0; p],
                upper: vec![1.0; p],
                kind,
                j_c,
            };
            let mut dq = [0.0; 6];
            let rep = law.compute(&sc.input(), &mut dq).expect("valid input");
            assert_eq!(
                rep.active_constraints, p as u32,
                "m = {m}: every constraint is past its safe bound"
            );
            assert_eq!(law.weights().len(), p, "one weight per constraint");
            assert_eq!(rep.task_rank, 6, "HJ full rank");
            assert!(dq.iter().all(|v| v.is_finite()), "finite command: {dq:?}");
            assert!(
                rep.lambda < DEFAULT_LAMBDA,
                "the adaptive gain slows the robot near many limits"
            );
        }
    }

    #[test]
    fn bad_input_is_refused_without_a_command() {
        let mut law = law();
        let mut dq = [7.0; 2];
        let mut sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        sc.s[0] = f64::NAN;
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::NonFinite),
            "non-finite constraint"
        );
        let mut sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        sc.lower[0] = 8.0;
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::Dimensions),
            "empty interval"
        );
        let mut sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        sc.kind.clear();
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::Dimensions),
            "kind slice too short"
        );
        let mut sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        sc.e_j_e = Mat::zeros(6, 3);
        assert_eq!(
            law.compute(&sc.input(), &mut dq),
            Err(LawError::Dimensions),
            "eJe with the wrong width"
        );
        let sc = cartesian([2.0, 4.0], 2.0, ConstraintKind::Joint);
        assert_eq!(
            law.compute(&sc.input(), &mut dq[..1]),
            Err(LawError::Dimensions),
            "dq too short"
        );
        assert_eq!(dq, [7.0; 2], "nothing written on refusal");
        assert!(law.weights().is_empty(), "no weights after a refused step");
    }
}
