//! Building blocks of the two weighted schemes, `fusion` (Kermorgant &
//! Chaumette, IROS 2011, "Avoiding joint limits with a low-level fusion
//! scheme") and `weighted` (Kermorgant & Chaumette, T-RO 2014, "Dealing with
//! constraints in sensor-based robot control"). Both control with
//! q̇ = −λ (HJ)⁺ H e, where the constrained features are stacked under the
//! main task with a weight that grows as the feature nears its limit.
//!
//! Everything here is a small pure function or a struct that allocates only in
//! its constructor, so the laws can call it in the 1 kHz tick:
//!
//! | item | 2011 | 2014 |
//! |---|---|---|
//! | [`Zones`]: limits, safe and activation intervals | (5), (11) | (11), (41) |
//! | [`activation`]: sigmoid μ, 0 at the safe bound, 1 at the activation bound | (12) | (44) |
//! | [`barrier_weight`]: 0 inside an interval, → ∞ at the limit, saturated at `h_max` | h∞ (26) | h^c (12) |
//! | [`h_min_fusion`]: weight that stops a joint at q^a | (21) | — |
//! | [`h_min_weighted`]: minimal weight for one active constraint | — | (39), (42) |
//! | [`adjugate`]: the matrices N and A | (14) | (34) |
//! | [`progress`]: ξ(‖e‖) for an unsafe desired position | (27) | (49) |
//! | [`adaptive_gain`]: λ(‖H‖) | — | (50) |
//! | [`Escape`]: α of the local-minimum escape | Alg. 1 | Alg. 1 |
//! | [`StackedSolver`]: x = (HJ)⁺ H e without the zero-weight rows | (8) | (17), (22) |
//!
//! Two misprints of the papers are corrected here and noted where they occur:
//! the upper branch of h^c (2014 eq. 12) divides by s⁺ − s (printed s^{s−} − s,
//! which would make the weight negative), and h∞ (2011 eq. 26) and μ (2011
//! eq. 12) use the activation bounds q^{a±} and the limits q^± as the 2014
//! versions (12) and (44) print them.

use faer::{Mat, MatMut, MatRef};

use super::linalg::{Svd, SvdFailure};
use super::{mat_finite, Constraints, LawError, Task};

/// Names of the interaction-matrix choice shared by both laws (2014 §III-A a).
pub const INTERACTION_CHOICES: &[&str] = &["current", "desired", "mean"];

/// Writes the main-task Jacobian for an interaction choice into the top-left
/// m × n block of `out`: 0 = current L_s, 1 = desired L_s*, 2 = mean ½(L_s + L_s*).
/// Unknown indices fall back to the current matrix. `out` must hold m × n.
pub fn task_jacobian_into(task: &Task, choice: usize, mut out: MatMut<'_, f64>) {
    let (m, n) = task.j.shape();
    for k in 0..n {
        for i in 0..m {
            out[(i, k)] = match choice {
                1 => task.j_desired[(i, k)],
                2 => 0.5 * (task.j[(i, k)] + task.j_desired[(i, k)]),
                _ => task.j[(i, k)],
            };
        }
    }
}

/// Checks what `check_input` leaves out about the constrained features:
/// every per-constraint slice has p entries, all values and the Jacobian are
/// finite, and each interval is proper (s⁻ < s⁺; an empty or inverted interval
/// is malformed input and reported as `Dimensions`).
pub fn check_constraints(c: &Constraints) -> Result<(), LawError> {
    let p = c.s.len();
    if c.lower.len() != p || c.upper.len() != p || c.kind.len() != p || c.j.nrows() != p {
        return Err(LawError::Dimensions);
    }
    let finite =
        c.s.iter()
            .chain(c.lower)
            .chain(c.upper)
            .all(|v| v.is_finite())
            && mat_finite(c.j);
    if !finite {
        return Err(LawError::NonFinite);
    }
    if c.lower.iter().zip(c.upper).any(|(lo, up)| lo >= up) {
        return Err(LawError::Dimensions);
    }
    Ok(())
}

/// The activation parameter actually used: ρ_a must be below ρ (2011 eq. 11,
/// 2014 eq. 41). When it is not, the activation bound is put halfway, ρ/2.
pub fn rho_a_effective(rho: f64, rho_a: f64) -> f64 {
    if rho_a < rho {
        rho_a
    } else {
        0.5 * rho
    }
}

/// Which side of its safe interval a feature is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Inside [s^{s−}, s^{s+}]: no weight.
    Safe,
    /// Below s^{s−}.
    Lower,
    /// Above s^{s+}.
    Upper,
}

/// The intervals of one constrained feature: limits [s⁻, s⁺], safe interval
/// [s^{s−}, s^{s+}] (2011 eq. 5, 2014 eq. 11) and activation interval
/// [s^{a−}, s^{a+}] where the activation becomes full (2011 eq. 11, 2014 eq. 41).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Zones {
    pub lower: f64,
    pub upper: f64,
    pub safe_lower: f64,
    pub safe_upper: f64,
    pub act_lower: f64,
    pub act_upper: f64,
}

impl Zones {
    /// Zones for limits [lower, upper] with safe margin ρ and activation
    /// margin ρ_a (fractions of the width; ρ_a < ρ, see [`rho_a_effective`]).
    pub fn new(lower: f64, upper: f64, rho: f64, rho_a: f64) -> Self {
        let width = upper - lower;
        let rho_a = rho_a_effective(rho, rho_a);
        Self {
            lower,
            upper,
            safe_lower: lower + rho * width,
            safe_upper: upper - rho * width,
            act_lower: lower + rho_a * width,
            act_upper: upper - rho_a * width,
        }
    }

    /// Middle of the limits, the reference s* used for a pure constraint.
    pub fn middle(&self) -> f64 {
        0.5 * (self.lower + self.upper)
    }

    pub fn side(&self, s: f64) -> Side {
        if s > self.safe_upper {
            Side::Upper
        } else if s < self.safe_lower {
            Side::Lower
        } else {
            Side::Safe
        }
    }
}

/// Sigmoid activation μ(s) ∈ [0, 1] (2011 eq. 12, 2014 eq. 44): 0 in the safe
/// interval, C^∞ rise between the safe bound (μ = 0) and the activation bound
/// (μ = 1), 1 beyond the activation bound.
pub fn activation(s: f64, z: &Zones) -> f64 {
    let mu = if s > z.safe_upper {
        if s >= z.act_upper {
            return 1.0;
        }
        // ½ (1 + tanh(1/(s^{a+} − s) − 1/(s − s^{s+})))
        0.5 * (1.0 + (1.0 / (z.act_upper - s) - 1.0 / (s - z.safe_upper)).tanh())
    } else if s < z.safe_lower {
        if s <= z.act_lower {
            return 1.0;
        }
        // ½ (1 − tanh(1/(s^{a−} − s) − 1/(s − s^{s−})))
        0.5 * (1.0 - (1.0 / (z.act_lower - s) - 1.0 / (s - z.safe_lower)).tanh())
    } else {
        return 0.0;
    };
    // ∞ − ∞ only for a transition band narrower than rounding: take the middle.
    if mu.is_nan() {
        0.5
    } else {
        mu
    }
}

/// Repulsive weight that is 0 inside [inner_lower, inner_upper] and grows to
/// ∞ at the limits: (s − inner⁺)/(s⁺ − s) above, (inner⁻ − s)/(s − s⁻) below.
/// With the safe interval as inner interval this is the generic weight h^c
/// (2014 eq. 12); with the activation interval it is h∞ (2011 eq. 26).
/// The value is saturated at `h_max`, which is also the value at and beyond
/// a limit, so the weight stays finite.
pub fn barrier_weight(
    s: f64,
    lower: f64,
    upper: f64,
    inner_lower: f64,
    inner_upper: f64,
    h_max: f64,
) -> f64 {
    let h = if s > inner_upper {
        if s >= upper {
            return h_max;
        }
        (s - inner_upper) / (upper - s)
    } else if s < inner_lower {
        if s <= lower {
            return h_max;
        }
        (inner_lower - s) / (s - lower)
    } else {
        return 0.0;
    };
    h.min(h_max)
}

/// Generic weight h^c (2014 eq. 12) on the safe interval, saturated at `h_max`.
pub fn generic_weight(s: f64, z: &Zones, h_max: f64) -> f64 {
    barrier_weight(s, z.lower, z.upper, z.safe_lower, z.safe_upper, h_max)
}

/// Adaptive weight h∞ (2011 eq. 26): 0 up to the activation bound, → ∞ at the
/// limit, saturated at `h_max`.
pub fn h_infinity(s: f64, z: &Zones, h_max: f64) -> f64 {
    barrier_weight(s, z.lower, z.upper, z.act_lower, z.act_upper, h_max)
}

/// Minimal joint weight of the fusion scheme (2011 eq. 21):
/// h_min = √(q̇_si / (N_ii (q_i^a − q_i^*))) in configuration C1 (the main
/// task alone drives the joint towards its limit), 0 in C2. `qdot_s_i` is
/// −N_s,i c (the main-task joint velocity up to λ/D), `n_ii` the diagonal
/// term of the adjugate N. Returns +∞ when a finite weight cannot stop the
/// joint (N_ii (q^a − q*) ≈ 0 in C1); callers saturate.
pub fn h_min_fusion(qdot_s_i: f64, n_ii: f64, q_a_minus_q_star: f64) -> f64 {
    if n_ii <= 0.0 {
        return 0.0;
    }
    let ratio = qdot_s_i / (n_ii * q_a_minus_q_star);
    if ratio > 0.0 {
        ratio.sqrt()
    } else {
        0.0
    }
}

/// Minimal weight of one active constraint (2014 eq. 42): √(c_i / a_i) when
/// c_i and a_i have the same sign (C1, the other features drive s_i towards
/// its limit), 0 otherwise (C2, self-avoidance). c_i, a_i are eq. (39):
/// c_i = −J_i A J_{\i}ᵀ H_{\i}² e_{\i}, a_i = J_i A J_iᵀ e_i. Returns +∞ for
/// a_i = 0 with c_i ≠ 0; callers saturate.
pub fn h_min_weighted(c_i: f64, a_i: f64) -> f64 {
    let ratio = c_i / a_i;
    if ratio > 0.0 {
        ratio.sqrt()
    } else {
        0.0
    }
}

/// Progress parameter ξ(‖e‖) ∈ [0, 1] (2011 eq. 27, 2014 eq. 49): 0 for
/// ‖e‖ ≤ e_0, 1 for ‖e‖ ≥ e_1, a C^∞ sigmoid between.
pub fn progress(e_norm: f64, e_0: f64, e_1: f64) -> f64 {
    if e_norm <= e_0 {
        return 0.0;
    }
    if e_norm >= e_1 {
        return 1.0;
    }
    let xi = 0.5 * (1.0 + (1.0 / (e_1 - e_norm) - 1.0 / (e_norm - e_0)).tanh());
    if xi.is_nan() {
        0.5
    } else {
        xi
    }
}

/// Adaptive gain (2014 eq. 50):
/// λ(‖H‖) = (λ₀ − λ∞) exp(−λ₀′ ‖H‖ / (λ₀ − λ∞)) + λ∞, so λ(0) = λ₀,
/// λ′(0) = −λ₀′ and λ → λ∞. When λ₀ ≤ λ∞ there is nothing to adapt and λ₀
/// is returned.
pub fn adaptive_gain(h_norm: f64, lambda_0: f64, lambda_inf: f64, lambda_0_prime: f64) -> f64 {
    let span = lambda_0 - lambda_inf;
    if span <= 0.0 {
        return lambda_0;
    }
    span * (-lambda_0_prime * h_norm / span).exp() + lambda_inf
}

/// Reference iteration period T of α⁺ and α⁻, s (see [`EscapeGains`]).
///
/// The papers give α⁺ = 1.05 and α⁻ = 0.99 per iteration of a loop whose
/// period they do not state; applied per tick of the 1 kHz daemon they would
/// mean α × 1000 within 0.14 s of stall and a relaxation of α − 1 with a time
/// constant of 0.1 s, much faster than the servoing itself (1/λ = 1–2 s at
/// the default gains). With T = 10 ms the same numbers give α × 1000 after
/// 1.4 s of stall and a relaxation time constant of −T / ln α⁻ ≈ 1 s: α builds
/// up and relaxes on the time scale of the closed loop, the weights rise
/// quickly and fall slowly as in Fig. 8 of the 2014 paper, and 10 ms is also
/// the period of the experiments' 100 Hz lockstep runs, so their per-tick
/// behaviour is the papers' per-iteration one.
pub const ESCAPE_PERIOD_S: f64 = 0.01;

/// Tuning of the local-minimum escape (Algorithm 1 of both papers).
///
/// α⁺ and α⁻ are the papers' per-iteration factors; they are applied per
/// `period_s` of time, whatever the tick period dt: over a tick α is
/// multiplied by (α⁺)^(dt/T) while stalled, and α − 1 by (α⁻)^(dt/T)
/// otherwise, so a run behaves the same at 1 kHz and at 100 Hz, and
/// α⁺α⁻ > 1 (the papers' condition for an escape) still means that α grows
/// faster than it relaxes over the same time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscapeGains {
    /// α⁺ > 1: growth per reference period T while stalled.
    pub alpha_plus: f64,
    /// α⁻ < 1: decay of α − 1 per reference period T otherwise.
    pub alpha_minus: f64,
    /// Saturation of α, so weights stay finite (not in the papers).
    pub alpha_max: f64,
    /// The reference iteration period T, s (> 0; [`ESCAPE_PERIOD_S`]).
    pub period_s: f64,
}

impl EscapeGains {
    /// α⁺, α⁻ and the saturation of α, per [`ESCAPE_PERIOD_S`].
    pub fn per_reference_period(alpha_plus: f64, alpha_minus: f64, alpha_max: f64) -> Self {
        Self {
            alpha_plus,
            alpha_minus,
            alpha_max,
            period_s: ESCAPE_PERIOD_S,
        }
    }
}

/// Checks the eJe that Algorithm 1 measures the end-effector velocity with:
/// 6 × n and finite.
pub fn check_twist_jacobian(e_j_e: MatRef<'_, f64>, n: usize) -> Result<(), LawError> {
    if e_j_e.ncols() != n {
        return Err(LawError::Dimensions);
    }
    if !mat_finite(e_j_e) {
        return Err(LawError::NonFinite);
    }
    Ok(())
}

/// ‖v_e‖ = ‖eJe q̇‖ of a joint velocity: the speed eq. (46) of the 2014
/// paper (v_0 in the 2011 listing) compares with its threshold.
pub fn end_effector_speed(e_j_e: MatRef<'_, f64>, dq: &[f64]) -> f64 {
    let n = e_j_e.ncols().min(dq.len());
    (0..e_j_e.nrows())
        .map(|r| (0..n).map(|k| e_j_e[(r, k)] * dq[k]).sum::<f64>().powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The escape factor α of Algorithm 1, which multiplies the constraint
/// weights. α = 1 until a local minimum is detected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Escape {
    alpha: f64,
}

impl Default for Escape {
    fn default() -> Self {
        Self::new()
    }
}

impl Escape {
    /// Below this α − 1 the factor is taken as exactly 1 again.
    const SNAP: f64 = 1e-12;

    pub const fn new() -> Self {
        Self { alpha: 1.0 }
    }

    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The α to apply this tick: the one left by the previous ticks while
    /// the escape is `on`; with it off, α is forgotten and 1.
    pub fn current(&mut self, on: bool) -> f64 {
        if !on {
            self.reset();
        }
        self.alpha
    }

    pub fn reset(&mut self) {
        self.alpha = 1.0;
    }

    /// One pass of Algorithm 1 over a tick of `dt_s` seconds: when `stalled`
    /// (a local minimum is detected), α ← (α⁺)^(dt/T) α (capped at
    /// `alpha_max`), else α ← 1 + (α⁻)^(dt/T) (α − 1); with dt = T this is
    /// the papers' α ← α⁺ α and α ← 1 + α⁻ (α − 1). A non-finite or negative
    /// dt, or a period T that is not positive, leaves α unchanged.
    ///
    /// The 2014 listing multiplies (α ← α⁺ α); the 2011 listing prints α ← α⁺,
    /// which could never raise α past α⁺, so both laws use the 2014 form.
    pub fn update(&mut self, stalled: bool, dt_s: f64, g: &EscapeGains) -> f64 {
        let r = dt_s / g.period_s;
        if !(r.is_finite() && r >= 0.0) {
            return self.alpha;
        }
        let next = if stalled {
            (g.alpha_plus.powf(r) * self.alpha).min(g.alpha_max)
        } else {
            1.0 + g.alpha_minus.powf(r) * (self.alpha - 1.0)
        };
        self.alpha = if !next.is_finite() || next - 1.0 < Self::SNAP {
            1.0
        } else {
            next
        };
        self.alpha
    }
}

/// Largest matrix whose adjugate [`adjugate`] computes.
pub const MAX_ADJUGATE: usize = 8;

/// Determinant of the k × k row-major matrix in `a[..k*k]`, by Gaussian
/// elimination with partial pivoting (destroys `a`).
fn det_in_place(a: &mut [f64], k: usize) -> f64 {
    let mut det = 1.0;
    for col in 0..k {
        let mut pivot = col;
        for r in col + 1..k {
            if a[r * k + col].abs() > a[pivot * k + col].abs() {
                pivot = r;
            }
        }
        let p = a[pivot * k + col];
        if p == 0.0 {
            return 0.0;
        }
        if pivot != col {
            for c in 0..k {
                a.swap(col * k + c, pivot * k + c);
            }
            det = -det;
        }
        det *= p;
        for r in col + 1..k {
            let f = a[r * k + col] / p;
            if f != 0.0 {
                for c in col..k {
                    a[r * k + c] -= f * a[col * k + c];
                }
            }
        }
    }
    det
}

/// Adjugate adj(M) (transpose of the cofactor matrix) of a square n × n
/// matrix, n ≤ [`MAX_ADJUGATE`], written into the top-left n × n of `out`.
/// This is N (2011 eq. 14) and A (2014 eq. 34). Works for singular M too
/// (adj M = det(M) M⁻¹ only when M is invertible). Returns `false` and writes
/// nothing when the shapes do not fit.
pub fn adjugate(m: MatRef<'_, f64>, mut out: MatMut<'_, f64>) -> bool {
    let n = m.nrows();
    if m.ncols() != n || n > MAX_ADJUGATE || out.nrows() < n || out.ncols() < n {
        return false;
    }
    if n == 1 {
        out[(0, 0)] = 1.0;
        return true;
    }
    let k = n - 1;
    let mut minor = [0.0; (MAX_ADJUGATE - 1) * (MAX_ADJUGATE - 1)];
    for i in 0..n {
        for j in 0..n {
            // Minor without row i and column j.
            let mut idx = 0;
            for r in (0..n).filter(|&r| r != i) {
                for c in (0..n).filter(|&c| c != j) {
                    minor[idx] = m[(r, c)];
                    idx += 1;
                }
            }
            let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            // adj(M)_{ji} = C_{ij}
            out[(j, i)] = sign * det_in_place(&mut minor[..k * k], k);
        }
    }
    true
}

/// The main-task rows of the stacked system: H_t J_t, H_t e_t with one
/// weight h^t for every task feature (2014 eq. 9–10).
#[derive(Clone, Copy)]
pub struct TaskRows<'a> {
    pub j: MatRef<'a, f64>,
    pub e: &'a [f64],
    pub h: f64,
}

/// The constrained-feature rows: weights h_i, errors e_i, Jacobian rows J_i.
#[derive(Clone, Copy)]
pub struct ConstraintRows<'a> {
    pub j: MatRef<'a, f64>,
    pub e: &'a [f64],
    pub h: &'a [f64],
}

/// Solves x = (HJ)⁺ H e for the stacked J = [J_t; J_c], e = [e_t; e_c],
/// H = Diag(h^t I, h_c) (2011 eq. 8, 2014 eq. 17), in a workspace sized once.
/// Rows of zero weight are left out, which gives the same solution (2014
/// eq. 22) on a smaller matrix.
pub struct StackedSolver {
    max_rows: usize,
    n_max: usize,
    hj: Mat<f64>,
    he: Vec<f64>,
    x: Vec<f64>,
    n: usize,
    svd: Svd,
}

impl StackedSolver {
    /// Workspace for up to `max_rows` stacked rows and `n` joints. Runs the
    /// SVD once so faer's lazily allocated buffers exist before the first tick.
    pub fn new(max_rows: usize, n: usize) -> Self {
        let max_rows = max_rows.max(1);
        let n_max = n.max(1);
        let mut svd = Svd::new(max_rows, n_max);
        svd.warm_up();
        Self {
            max_rows,
            n_max,
            hj: Mat::zeros(max_rows, n_max),
            he: vec![0.0; max_rows],
            x: vec![0.0; n_max],
            n: 0,
            svd,
        }
    }

    /// Computes x = (HJ)⁺ H e; returns the rank of HJ (singular values above
    /// `rcond` σ_max). With no row of non-zero weight, x = 0 and the rank is 0.
    pub fn solve(
        &mut self,
        task: TaskRows,
        cons: ConstraintRows,
        rcond: f64,
    ) -> Result<usize, SvdFailure> {
        let (m, n) = task.j.shape();
        let p = cons.h.len();
        let shapes_ok = n <= self.n_max
            && task.e.len() == m
            && cons.e.len() == p
            && cons.j.nrows() == p
            && (p == 0 || cons.j.ncols() == n);
        if !shapes_ok {
            return Err(SvdFailure);
        }
        let use_task = task.h > 0.0;
        let rows = if use_task { m } else { 0 } + cons.h.iter().filter(|&&h| h > 0.0).count();
        if rows > self.max_rows {
            return Err(SvdFailure);
        }
        self.n = n;
        self.x[..n].fill(0.0);
        if rows == 0 || n == 0 {
            return Ok(0);
        }
        let mut r = 0;
        if use_task {
            for i in 0..m {
                for k in 0..n {
                    self.hj[(r, k)] = task.h * task.j[(i, k)];
                }
                self.he[r] = task.h * task.e[i];
                r += 1;
            }
        }
        for (i, (&h, &e)) in cons.h.iter().zip(cons.e).enumerate() {
            if h > 0.0 {
                for k in 0..n {
                    self.hj[(r, k)] = h * cons.j[(i, k)];
                }
                self.he[r] = h * e;
                r += 1;
            }
        }
        self.svd
            .decompose(self.hj.as_ref().submatrix(0, 0, rows, n))?;
        Ok(self.svd.solve(rcond, &self.he[..rows], &mut self.x[..n]))
    }

    /// x of the last solve (n entries).
    pub fn x(&self) -> &[f64] {
        &self.x[..self.n]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::DEFAULT_RCOND;
    use proptest::prelude::*;

    fn zones() -> Zones {
        // Limits [−1, 1]: safe interval [−0.6, 0.6], activation bounds ±0.8.
        Zones::new(-1.0, 1.0, 0.2, 0.1)
    }

    #[test]
    fn zones_follow_equations_5_and_11() {
        let z = zones();
        assert!(
            (z.safe_upper - 0.6).abs() < 1e-15,
            "q^{{s+}} = q⁺ − ρ (q⁺ − q⁻), got {}",
            z.safe_upper
        );
        assert!(
            (z.safe_lower + 0.6).abs() < 1e-15,
            "q^{{s−}} = q⁻ + ρ (q⁺ − q⁻), got {}",
            z.safe_lower
        );
        assert!(
            (z.act_upper - 0.8).abs() < 1e-15,
            "q^{{a+}} uses ρ_a, got {}",
            z.act_upper
        );
        assert!(
            (z.act_lower + 0.8).abs() < 1e-15,
            "q^{{a−}} uses ρ_a, got {}",
            z.act_lower
        );
        let clamped = Zones::new(-1.0, 1.0, 0.2, 0.3);
        assert!(
            (clamped.act_upper - 0.8).abs() < 1e-15,
            "ρ_a ≥ ρ is taken as ρ/2"
        );
    }

    #[test]
    fn generic_weight_is_zero_when_safe_continuous_increasing_and_saturated_at_the_limit() {
        let z = zones();
        let h_max = 100.0;
        for s in [-0.6, -0.3, 0.0, 0.45, 0.6] {
            assert_eq!(
                generic_weight(s, &z, h_max),
                0.0,
                "h^c must be 0 in the safe interval (s = {s})"
            );
        }
        let eps = 1e-9;
        assert!(
            generic_weight(0.6 + eps, &z, h_max) < 1e-8,
            "h^c continuous at the upper safe bound"
        );
        assert!(
            generic_weight(-0.6 - eps, &z, h_max) < 1e-8,
            "h^c continuous at the lower safe bound"
        );
        // Eq. (12) by hand: s = 0.8 → (0.8 − 0.6)/(1 − 0.8) = 1; s = −0.9 → 0.3/0.1 = 3.
        assert!(
            (generic_weight(0.8, &z, h_max) - 1.0).abs() < 1e-12,
            "upper branch of eq. 12"
        );
        assert!(
            (generic_weight(-0.9, &z, h_max) - 3.0).abs() < 1e-12,
            "lower branch of eq. 12"
        );
        let mut last = 0.0;
        for k in 1..200 {
            let s = 0.6 + 0.4 * k as f64 / 200.0;
            let h = generic_weight(s, &z, h_max);
            assert!(
                h > last || h == h_max,
                "h^c must increase towards the limit: h({s}) = {h} after {last}"
            );
            last = h;
        }
        assert_eq!(
            generic_weight(1.0, &z, h_max),
            h_max,
            "saturated at h_max at the upper limit"
        );
        assert_eq!(
            generic_weight(-1.0, &z, h_max),
            h_max,
            "saturated at h_max at the lower limit"
        );
        assert_eq!(
            generic_weight(1.5, &z, h_max),
            h_max,
            "saturated beyond the limit"
        );
        assert_eq!(
            generic_weight(1.0 - 1e-9, &z, h_max),
            h_max,
            "huge values saturate before the limit"
        );
    }

    #[test]
    fn h_infinity_starts_at_the_activation_bound() {
        let z = zones();
        assert_eq!(
            h_infinity(0.7, &z, 100.0),
            0.0,
            "h∞ is 0 between the safe and activation bounds"
        );
        assert_eq!(h_infinity(0.8, &z, 100.0), 0.0, "h∞(q^a) = 0 (eq. 26)");
        assert!(
            (h_infinity(0.9, &z, 100.0) - 1.0).abs() < 1e-12,
            "(0.9 − 0.8)/(1 − 0.9) = 1"
        );
        assert!(
            (h_infinity(-0.95, &z, 100.0) - 3.0).abs() < 1e-12,
            "(−0.8 + 0.95)/(−0.95 + 1) = 3"
        );
    }

    #[test]
    fn sigmoid_activation_is_zero_and_one_at_its_ends_and_continuous() {
        let z = zones();
        assert_eq!(activation(0.6, &z), 0.0, "μ(q^{{s+}}) = 0");
        assert_eq!(activation(-0.6, &z), 0.0, "μ(q^{{s−}}) = 0");
        assert_eq!(activation(0.0, &z), 0.0, "μ = 0 in the safe interval");
        assert_eq!(activation(0.8, &z), 1.0, "μ(q^{{a+}}) = 1");
        assert_eq!(activation(-0.8, &z), 1.0, "μ(q^{{a−}}) = 1");
        assert_eq!(
            activation(0.95, &z),
            1.0,
            "μ = 1 beyond the activation bound"
        );
        assert!(
            (activation(0.7, &z) - 0.5).abs() < 1e-12,
            "μ = ½ halfway (symmetric sigmoid)"
        );
        assert!(
            (activation(-0.7, &z) - 0.5).abs() < 1e-12,
            "μ = ½ halfway on the lower side"
        );
        let eps = 1e-7;
        assert!(
            activation(0.6 + eps, &z) < 1e-6,
            "continuous at the safe bound"
        );
        assert!(
            activation(0.8 - eps, &z) > 1.0 - 1e-6,
            "continuous at the activation bound"
        );
        assert!(
            activation(-0.6 - eps, &z) < 1e-6,
            "continuous at the lower safe bound"
        );
        assert!(
            activation(-0.8 + eps, &z) > 1.0 - 1e-6,
            "continuous at the lower activation bound"
        );
        let mut last = 0.0;
        for k in 1..100 {
            let s = 0.6 + 0.2 * k as f64 / 100.0;
            let mu = activation(s, &z);
            assert!(
                mu >= last,
                "μ non-decreasing towards the limit: μ({s}) = {mu} < {last}"
            );
            last = mu;
        }
    }

    #[test]
    fn progress_parameter_of_equation_27_fades_the_weights_near_completion() {
        assert_eq!(progress(0.0, 0.01, 0.1), 0.0, "ξ = 0 at completion");
        assert_eq!(progress(0.01, 0.01, 0.1), 0.0, "ξ(e_0) = 0");
        assert_eq!(progress(0.1, 0.01, 0.1), 1.0, "ξ(e_1) = 1");
        assert_eq!(progress(3.0, 0.01, 0.1), 1.0, "ξ = 1 far from completion");
        assert!(
            (progress(0.055, 0.01, 0.1) - 0.5).abs() < 1e-12,
            "ξ = ½ halfway"
        );
        assert!(progress(0.01 + 1e-7, 0.01, 0.1) < 1e-6, "continuous at e_0");
        assert!(
            progress(0.1 - 1e-7, 0.01, 0.1) > 1.0 - 1e-6,
            "continuous at e_1"
        );
    }

    #[test]
    fn adaptive_gain_of_equation_50_starts_at_lambda_0_slopes_at_minus_lambda_0_prime_and_tends_to_lambda_inf(
    ) {
        let (l0, linf, l0p) = (1.0, 0.1, 0.5);
        assert!(
            (adaptive_gain(0.0, l0, linf, l0p) - l0).abs() < 1e-15,
            "λ(0) = λ₀"
        );
        let d = 1e-6;
        let slope = (adaptive_gain(d, l0, linf, l0p) - adaptive_gain(0.0, l0, linf, l0p)) / d;
        assert!((slope + l0p).abs() < 1e-5, "λ′(0) = −λ₀′, got {slope}");
        assert!(
            (adaptive_gain(1e3, l0, linf, l0p) - linf).abs() < 1e-12,
            "λ → λ∞ for huge weights"
        );
        // By hand: ‖H‖ = 0.5 → 0.9 exp(−0.25/0.9) + 0.1 = 0.781719…
        let hand = 0.9 * (-0.25f64 / 0.9).exp() + 0.1;
        assert!(
            (adaptive_gain(0.5, l0, linf, l0p) - hand).abs() < 1e-15,
            "eq. 50 at ‖H‖ = 0.5"
        );
        assert!(
            (hand - 0.781_719).abs() < 1e-6,
            "hand value 0.781719, got {hand}"
        );
        assert_eq!(
            adaptive_gain(2.0, 0.05, 0.1, 0.5),
            0.05,
            "λ₀ ≤ λ∞: constant λ₀"
        );
    }

    #[test]
    fn adjugate_matches_equation_18_for_the_two_joint_example() {
        // J_s = [a b; c d], G = diag(g1, g2): N = adj(J_sᵀJ_s + G) is eq. (18).
        let (a, b, c, d, g1, g2) = (1.0, 2.0, 3.0, 4.0, 0.5, 0.25);
        let m = Mat::from_fn(2, 2, |i, j| match (i, j) {
            (0, 0) => a * a + c * c + g1,
            (1, 1) => b * b + d * d + g2,
            _ => a * b + c * d,
        });
        let mut n = Mat::zeros(2, 2);
        assert!(adjugate(m.as_ref(), n.as_mut()), "2 × 2 fits");
        let expected = [
            [b * b + d * d + g2, -a * b - c * d],
            [-a * b - c * d, a * a + c * c + g1],
        ];
        for (i, row) in expected.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                assert!(
                    (n[(i, j)] - v).abs() < 1e-12,
                    "N[{i},{j}] = {} but eq. 18 gives {v}",
                    n[(i, j)]
                );
            }
        }
    }

    #[test]
    fn adjugate_equals_determinant_times_inverse_and_survives_singular_matrices() {
        let m = Mat::from_fn(4, 4, |i, j| {
            if i == j {
                4.0 + i as f64
            } else {
                1.0 / (1.0 + i as f64 + j as f64)
            }
        });
        let mut adj = Mat::zeros(6, 6);
        assert!(adjugate(m.as_ref(), adj.as_mut()), "4 × 4 fits");
        let prod = &m * adj.as_ref().submatrix(0, 0, 4, 4);
        let mut buf: Vec<f64> = (0..16).map(|k| m[(k / 4, k % 4)]).collect();
        let det = det_in_place(&mut buf, 4);
        for i in 0..4 {
            for j in 0..4 {
                let want = if i == j { det } else { 0.0 };
                assert!(
                    (prod[(i, j)] - want).abs() < 1e-9 * det.abs(),
                    "M adj(M) = det(M) I at [{i},{j}]"
                );
            }
        }
        // Rank n − 1: the adjugate has rank 1 and is not zero.
        let rows = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [5.0, 7.0, 9.0]]; // r₃ = r₁ + r₂
        let s = Mat::from_fn(3, 3, |i, j| rows[i][j]);
        let mut adj_s = Mat::zeros(3, 3);
        assert!(adjugate(s.as_ref(), adj_s.as_mut()), "3 × 3 fits");
        let prod_s = &s * &adj_s;
        assert!(prod_s.norm_max() < 1e-9, "M adj(M) = 0 for a singular M");
        assert!(
            adj_s.norm_max() > 0.1,
            "a rank-2 3 × 3 matrix has a non-zero adjugate"
        );
        assert!(
            !adjugate(Mat::<f64>::zeros(2, 3).as_ref(), adj_s.as_mut()),
            "non-square refused"
        );
    }

    #[test]
    fn two_d_cartesian_example_of_section_iii_c4_gives_h_min_one_and_weight_one_half() {
        // 2014 §III-C4, eq. (45): J_x = I₂, J_d = [1 0], A = adj(J_xᵀJ_x) = I₂,
        // robot at x0 = (0, 4), desired x1 = (−2, 0), d = 2, d* = 4, d^a = 1, d^s = 3.
        let j_x = Mat::<f64>::identity(2, 2);
        let e_x = [2.0, 4.0];
        let j_d = [1.0, 0.0];
        let e_d = 2.0 - 4.0;
        let jtj = j_x.transpose() * &j_x;
        let mut a = Mat::zeros(2, 2);
        assert!(adjugate(jtj.as_ref(), a.as_mut()), "2 × 2 fits");
        let ja = [
            j_d[0] * a[(0, 0)] + j_d[1] * a[(1, 0)],
            j_d[0] * a[(0, 1)] + j_d[1] * a[(1, 1)],
        ];
        let w = [e_x[0], e_x[1]]; // J_xᵀ H_x² e_x with H_x = I
        let c = -(ja[0] * w[0] + ja[1] * w[1]);
        let a_d = (ja[0] * j_d[0] + ja[1] * j_d[1]) * e_d;
        assert!((c + 2.0).abs() < 1e-15, "c = [−1 0] e_x = −2, got {c}");
        assert!((a_d + 2.0).abs() < 1e-15, "a = −2, got {a_d}");
        let h_min = h_min_weighted(c, a_d);
        assert!(
            (h_min - 1.0).abs() < 1e-15,
            "h_min = 1 (eq. 42), got {h_min}"
        );
        // Interval [0, 8] with ρ = 0.375, ρ_a = 0.125 puts d^s = 3, d^a = 1, d* = middle = 4.
        let z = Zones::new(0.0, 8.0, 0.375, 0.125);
        assert!(
            (z.safe_lower - 3.0).abs() < 1e-15 && (z.act_lower - 1.0).abs() < 1e-15,
            "d^s = 3, d^a = 1"
        );
        let h = activation(2.0, &z) * h_min;
        assert!(
            (h - 0.5).abs() < 1e-12,
            "h = μ(d) h_min = 0.5 (eq. 43), got {h}"
        );
        // Desired x2 = (2, 0): c = 2, self-avoidance, h_min = 0.
        let c2 = -(ja[0] * -2.0 + ja[1] * 4.0);
        assert_eq!(
            h_min_weighted(c2, a_d),
            0.0,
            "C2 gives a null minimal weight"
        );
    }

    #[test]
    fn equation_21_minimal_weight_is_zero_when_the_main_task_moves_the_joint_away() {
        assert!(
            (h_min_fusion(0.1, 1.0, 0.2) - 0.5f64.sqrt()).abs() < 1e-15,
            "√(0.1 / 0.2)"
        );
        assert_eq!(
            h_min_fusion(-0.1, 1.0, 0.2),
            0.0,
            "C2: main task already avoids the limit"
        );
        assert_eq!(h_min_fusion(0.1, 1.0, -0.2), 0.0, "C2 on the lower bound");
        assert!(
            (h_min_fusion(-0.1, 2.0, -0.2) - 0.5).abs() < 1e-15,
            "C1 on the lower bound: √(0.1/0.4)"
        );
        assert_eq!(
            h_min_fusion(0.1, 0.0, 0.2),
            0.0,
            "degenerate N_ii gives no weight"
        );
    }

    #[test]
    fn algorithm_1_raises_alpha_while_stalled_and_relaxes_it_afterwards() {
        let g = EscapeGains {
            alpha_plus: 1.05,
            alpha_minus: 0.99,
            alpha_max: 1e3,
            period_s: 0.01,
        };
        let mut esc = Escape::new();
        for k in 1..=20 {
            // dt = T: one tick is one iteration of the papers.
            let a = esc.update(true, 0.01, &g);
            assert!(
                (a - 1.05f64.powi(k)).abs() < 1e-12,
                "α = α⁺^k while stalled, step {k}: {a}"
            );
        }
        let peak = esc.alpha();
        let mut last = peak;
        for k in 1..=50 {
            let a = esc.update(false, 0.01, &g);
            let want = 1.0 + 0.99f64.powi(k) * (peak - 1.0);
            assert!(
                (a - want).abs() < 1e-12,
                "α − 1 decays by α⁻ per step: {a} vs {want}"
            );
            assert!(a < last && a > 1.0, "α decreases towards 1");
            last = a;
        }
        for _ in 0..1000 {
            esc.update(true, 0.01, &g);
        }
        assert_eq!(esc.alpha(), 1e3, "α saturates at alpha_max");
        esc.reset();
        assert_eq!(esc.alpha(), 1.0, "reset forgets α");
    }

    #[test]
    fn algorithm_1_rates_are_per_reference_period_whatever_the_tick_period() {
        let g = EscapeGains {
            alpha_plus: 1.05,
            alpha_minus: 0.99,
            alpha_max: 1e3,
            period_s: 0.01,
        };
        // 1 s of stall: 1000 ticks at 1 kHz, 100 at 100 Hz, one of 1 s.
        let (mut fast, mut slow, mut one) = (Escape::new(), Escape::new(), Escape::new());
        for _ in 0..1000 {
            fast.update(true, 1e-3, &g);
        }
        for _ in 0..100 {
            slow.update(true, 1e-2, &g);
        }
        one.update(true, 1.0, &g);
        let want = 1.05f64.powi(100);
        for (name, e) in [("1 kHz", fast), ("100 Hz", slow), ("1 s", one)] {
            assert!(
                (e.alpha() - want).abs() < 1e-9 * want,
                "{name}: α = α⁺^(1 s / T) = {want}, got {}",
                e.alpha()
            );
        }
        // 0.5 s of relaxation.
        for _ in 0..500 {
            fast.update(false, 1e-3, &g);
        }
        for _ in 0..50 {
            slow.update(false, 1e-2, &g);
        }
        let want = 1.0 + 0.99f64.powi(50) * (1.05f64.powi(100) - 1.0);
        for (name, e) in [("1 kHz", fast), ("100 Hz", slow)] {
            assert!(
                (e.alpha() - want).abs() < 1e-9 * want,
                "{name}: α − 1 decays by α⁻^(0.5 s / T): {want}, got {}",
                e.alpha()
            );
        }
        // α⁺α⁻ > 1 still means growth: alternate stalled and moving ticks at 1 kHz.
        let mut alt = Escape::new();
        for k in 0..2000 {
            alt.update(k % 2 == 0, 1e-3, &g);
        }
        assert!(
            alt.alpha() > 2.0,
            "half the time stalled, α⁺α⁻ = 1.0395 > 1: α still grows, got {}",
            alt.alpha()
        );
        let before = fast.alpha();
        for dt in [f64::NAN, -1e-3, f64::INFINITY] {
            assert_eq!(fast.update(true, dt, &g), before, "dt = {dt}: α unchanged");
        }
        let bad = EscapeGains { period_s: 0.0, ..g };
        assert_eq!(fast.update(true, 1e-3, &bad), before, "T = 0: α unchanged");
    }

    #[test]
    fn stacked_solver_leaves_zero_weight_rows_out_as_equation_22_says() {
        let mut solver = StackedSolver::new(10, 3);
        let j_t = Mat::from_fn(3, 3, |i, j| if i == j { 2.0 } else { 0.1 * (i + j) as f64 });
        let e_t = [0.3, -0.2, 0.1];
        let j_c = Mat::from_fn(2, 3, |i, j| (i + 2 * j) as f64);
        let e_c = [5.0, -7.0];
        let task = TaskRows {
            j: j_t.as_ref(),
            e: &e_t,
            h: 1.0,
        };
        let r0 = solver.solve(
            task,
            ConstraintRows {
                j: j_c.as_ref(),
                e: &e_c,
                h: &[0.0, 0.0],
            },
            DEFAULT_RCOND,
        );
        assert_eq!(r0, Ok(3), "full rank main task");
        let x0: Vec<f64> = solver.x().to_vec();
        let r1 = solver.solve(
            task,
            ConstraintRows {
                j: j_c.as_ref().submatrix(0, 0, 0, 3),
                e: &[],
                h: &[],
            },
            DEFAULT_RCOND,
        );
        assert_eq!(r1, Ok(3), "same system without constraints");
        for (a, b) in x0.iter().zip(solver.x()) {
            assert!(
                (a - b).abs() < 1e-14,
                "zero-weight rows change nothing: {a} vs {b}"
            );
        }
        let none = solver.solve(
            TaskRows {
                j: j_t.as_ref(),
                e: &e_t,
                h: 0.0,
            },
            ConstraintRows {
                j: j_c.as_ref(),
                e: &e_c,
                h: &[0.0, 0.0],
            },
            DEFAULT_RCOND,
        );
        assert_eq!(none, Ok(0), "no weighted row: rank 0");
        assert!(solver.x().iter().all(|&v| v == 0.0), "and x = 0");
    }

    /// A random m × n matrix with entries in [−1, 1].
    fn matrix(m: usize, n: usize, seed: &[f64]) -> Mat<f64> {
        Mat::from_fn(m, n, |i, j| seed[(i * n + j) % seed.len()])
    }

    /// σ_min / σ_max of a matrix.
    fn inverse_condition(a: MatRef<'_, f64>) -> f64 {
        let mut svd = Svd::new(a.nrows(), a.ncols());
        if svd.decompose(a).is_err() {
            return 0.0;
        }
        let s = svd.singular_values();
        s[s.len() - 1] / s[0]
    }

    /// (c_i, a_i) of eq. (39) for the main task (H_t = I) and one constraint row.
    fn c_and_a(j_t: &Mat<f64>, e_t: &[f64], j_i: &[f64], e_i: f64) -> (f64, f64) {
        let n = j_t.ncols();
        let jtj = j_t.transpose() * j_t;
        let mut a = Mat::zeros(n, n);
        assert!(adjugate(jtj.as_ref(), a.as_mut()), "fits");
        let w: Vec<f64> = (0..n)
            .map(|k| (0..j_t.nrows()).map(|r| j_t[(r, k)] * e_t[r]).sum())
            .collect();
        let ja: Vec<f64> = (0..n)
            .map(|k| (0..n).map(|l| j_i[l] * a[(l, k)]).sum())
            .collect();
        let c = -ja.iter().zip(&w).map(|(x, y)| x * y).sum::<f64>();
        let a_i = ja.iter().zip(j_i).map(|(x, y)| x * y).sum::<f64>() * e_i;
        (c, a_i)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// 2014 §III-C: with one active constraint weighted at or above h_min,
        /// ṡ_i e_i ≤ 0 (the feature moves towards s*, away from its limit);
        /// at h_min exactly it stops (eq. 40), below h_min in C1 it keeps going.
        #[test]
        fn one_constraint_at_or_above_h_min_moves_away_from_its_limit(
            n in 2usize..=6,
            extra in 0usize..=4,
            seed in proptest::collection::vec(-1.0f64..1.0, 60),
            e_t_seed in proptest::collection::vec(-1.0f64..1.0, 10),
            j_i in proptest::collection::vec(-1.0f64..1.0, 6),
            e_i in prop_oneof![-2.0f64..-0.05, 0.05f64..2.0],
            k in 1.0f64..4.0,
        ) {
            let m = n + extra;
            let j_t = matrix(m, n, &seed);
            prop_assume!(inverse_condition(j_t.as_ref()) > 1e-2);
            let j_i = &j_i[..n];
            prop_assume!(j_i.iter().map(|v| v * v).sum::<f64>() > 1e-2);
            let e_t = &e_t_seed[..m];
            let (c, a) = c_and_a(&j_t, e_t, j_i, e_i);
            let h_min = h_min_weighted(c, a);
            let mut solver = StackedSolver::new(m + 1, n);
            let j_c = Mat::from_fn(1, n, |_, l| j_i[l]);
            let mut s_dot = |h: f64| -> Result<(f64, f64), TestCaseError> {
                let rank = solver.solve(
                    TaskRows { j: j_t.as_ref(), e: e_t, h: 1.0 },
                    ConstraintRows { j: j_c.as_ref(), e: &[e_i], h: &[h] },
                    DEFAULT_RCOND,
                );
                prop_assert_eq!(rank, Ok(n), "full-rank stack");
                let x = solver.x();
                let x_norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
                let j_norm = j_i.iter().map(|v| v * v).sum::<f64>().sqrt();
                // q̇ = −λ x with λ = 1, ṡ_i = J_i q̇; the second value bounds rounding.
                Ok((-j_i.iter().zip(x).map(|(a, b)| a * b).sum::<f64>(), 1e-9 * (1.0 + j_norm * x_norm)))
            };
            if h_min > 0.0 {
                prop_assume!(h_min > 1e-3 && h_min < 1e4);
                let (at, tol) = s_dot(h_min)?;
                prop_assert!(at.abs() <= tol, "h = h_min stops the feature (eq. 40): ṡ = {}", at);
                let (above, tol) = s_dot(k * h_min)?;
                prop_assert!(above * e_i <= tol, "h = {} h_min: ṡ e = {} must be ≤ 0", k, above * e_i);
                let (below, tol) = s_dot(0.5 * h_min)?;
                prop_assert!(below * e_i > tol, "h_min is minimal: h = h_min/2 still approaches the limit");
            } else {
                let (any, tol) = s_dot(0.25 * k)?;
                prop_assert!(any * e_i <= tol, "C2: every weight keeps ṡ e = {} ≤ 0", any * e_i);
            }
        }

        /// 2011 eq. (20)–(21): one unsafe joint past its activation bound with
        /// weight ≥ h_min stops or moves back towards the safe interval.
        #[test]
        fn one_joint_past_its_activation_bound_with_weight_at_least_h_min_does_not_go_further(
            n in 2usize..=6,
            extra in 0usize..=4,
            seed in proptest::collection::vec(-1.0f64..1.0, 60),
            e_s_seed in proptest::collection::vec(-1.0f64..1.0, 10),
            joint in 0usize..6,
            past in 0.0f64..0.19,
            upper in proptest::bool::ANY,
            k in 1.0f64..4.0,
        ) {
            let m = n + extra;
            let i = joint % n;
            let j_s = matrix(m, n, &seed);
            prop_assume!(inverse_condition(j_s.as_ref()) > 1e-2);
            let e_s = &e_s_seed[..m];
            let z = zones();
            let (q, q_star, q_a) = if upper {
                (z.act_upper + past, z.safe_upper, z.act_upper)
            } else {
                (z.act_lower - past, z.safe_lower, z.act_lower)
            };
            let jtj = j_s.transpose() * &j_s;
            let mut n_s = Mat::zeros(n, n);
            prop_assert!(adjugate(jtj.as_ref(), n_s.as_mut()));
            let c: Vec<f64> = (0..n).map(|kk| (0..m).map(|r| j_s[(r, kk)] * e_s[r]).sum()).collect();
            let qdot_s_i = -(0..n).map(|l| n_s[(i, l)] * c[l]).sum::<f64>();
            let h_min = h_min_fusion(qdot_s_i, n_s[(i, i)], q_a - q_star);
            prop_assume!(h_min > 0.0 && h_min < 1e4);
            let d_q = Mat::from_fn(1, n, |_, l| if l == i { 1.0 } else { 0.0 });
            let mut solver = StackedSolver::new(m + 1, n);
            let rank = solver.solve(
                TaskRows { j: j_s.as_ref(), e: e_s, h: 1.0 },
                ConstraintRows { j: d_q.as_ref(), e: &[q - q_star], h: &[k * h_min] },
                DEFAULT_RCOND,
            );
            prop_assert_eq!(rank, Ok(n));
            let x = solver.x();
            let tol = 1e-9 * (1.0 + x.iter().map(|v| v.abs()).sum::<f64>());
            let qdot_i = -x[i];
            prop_assert!(qdot_i * (q - q_star) <= tol, "q̇_i (q_i − q_i*) = {} must be ≤ 0", qdot_i * (q - q_star));
        }
    }
}
