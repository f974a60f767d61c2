//! Secondary costs of the gradient-projection schemes, with their gradients:
//! the joint-limit, singularity and global costs of Marchand, Chaumette &
//! Rizzo 1996 (§3, eq. 7–22), used by `gpm`, and the occlusion cost of
//! Mansard & Chaumette 2005 (§IV-C, eq. 30–31), used by `directional`
//! (which also reuses the activation-threshold joint cost: Mansard's eq. 28–29
//! are Marchand's eq. 15–17 with β = 1).
//!
//! Every function writes into caller-provided slices and allocates nothing.
//!
//! | symbol | meaning |
//! |---|---|
//! | q, q_min, q_max | joint positions and limits (rad or m) |
//! | q_end | middle of the joint range (eq. 7) |
//! | Δq = q_max − q_min | joint range |
//! | β | amplitude of the joint-limit costs (eq. 8, 12, 16) |
//! | α | decay of the reference joint trajectory q*(t) (eq. 10) |
//! | ρ | activation-threshold fraction of the range (eq. 15) |
//! | ε | saturation of the Jacobian determinant (eq. 21) |
//! | K | weight of the singularity cost in the global cost (eq. 22) |
//! | d = x_o − x_k | image offset between the occluder and the closest target point |
//! | β_o | sharpness of the occlusion cost e^{−β_o ‖d‖²} (Mansard eq. 30) |
//!
//! Where the papers' printed formulas contradict their own derivation, the
//! derivation wins and the function's doc says so (eq. 11, 14, 19).

use super::{LawError, OccluderView, MAX_DOF};
use faer::{MatMut, MatRef};
use kinematics::Robot;

/// Middle of the joint range, q_end = (q_max + q_min) / 2 (eq. 7).
#[inline]
pub fn q_end(q_min: f64, q_max: f64) -> f64 {
    0.5 * (q_max + q_min)
}

/// Activation thresholds (q̃_min, q̃_max) of one joint (Marchand eq. 15,
/// Mansard eq. 28): q̃_min = q_min + ρ Δq, q̃_max = q_max − ρ Δq.
#[inline]
pub fn activation_thresholds(q_min: f64, q_max: f64, rho: f64) -> (f64, f64) {
    let range = q_max - q_min;
    (q_min + rho * range, q_max - rho * range)
}

/// Checks that the joint limits are finite and every range is positive,
/// so that the costs never divide by zero.
pub fn check_limits(q_min: &[f64], q_max: &[f64]) -> Result<(), LawError> {
    let ok = q_min
        .iter()
        .zip(q_max)
        .all(|(lo, hi)| lo.is_finite() && hi.is_finite() && hi > lo);
    if ok {
        Ok(())
    } else {
        Err(LawError::NonFinite)
    }
}

/// Joint-limit avoidance by position specification (eq. 8–9):
/// h = β/2 Σ (q_i − q_end,i)² / Δq_i, g_i = β (q_i − q_end,i) / Δq_i.
/// Writes g into `grad` (n) and returns h. Limits must pass `check_limits`.
pub fn position_cost(q: &[f64], q_min: &[f64], q_max: &[f64], beta: f64, grad: &mut [f64]) -> f64 {
    let mut h = 0.0;
    for (((g, &qi), &lo), &hi) in grad.iter_mut().zip(q).zip(q_min).zip(q_max) {
        let range = hi - lo;
        let offset = qi - q_end(lo, hi);
        h += 0.5 * beta * offset * offset / range;
        *g = beta * offset / range;
    }
    h
}

/// The reference joint trajectory of the velocity specification and its
/// time derivative: the solution of eq. 10, q̇* = −α (q* − q_end) / Δq, from
/// q*(0) = q0:
/// q*(t) = (q0 − q_end) e^{−α t / Δq} + q_end.
///
/// The printed eq. 11 divides α t by (Δq + q_end); that does not solve
/// eq. 10 (nor is it dimensionally consistent), so the exponent here is the
/// one of the differential equation. Returns (q*(t), q̇*(t)).
#[inline]
pub fn reference_trajectory(q0: f64, q_min: f64, q_max: f64, alpha: f64, t: f64) -> (f64, f64) {
    let range = q_max - q_min;
    let end = q_end(q_min, q_max);
    let q_star = (q0 - end) * (-alpha * t / range).exp() + end;
    (q_star, -alpha * (q_star - end) / range)
}

/// Joint-limit avoidance by velocity specification (eq. 12–14):
/// h = β/2 Σ (q_i − q*_i(t))², g_i = β (q_i − q*_i(t)), and the partial
/// time derivative of the gradient, ∂g_i/∂t = −β q̇*_i(t) = α β (q*_i − q_end,i) / Δq_i.
///
/// The printed eq. 14 carries the opposite sign, which is not the derivative
/// of eq. 13 with q̇* from eq. 10; the derivative is used so that the
/// feed-forward term of eq. 6 moves the joints along q*(t).
/// Writes g and ∂g/∂t (n each) and returns h.
#[allow(clippy::too_many_arguments)]
pub fn velocity_cost(
    q: &[f64],
    q0: &[f64],
    q_min: &[f64],
    q_max: &[f64],
    alpha: f64,
    beta: f64,
    t: f64,
    grad: &mut [f64],
    dgrad_dt: &mut [f64],
) -> f64 {
    let mut h = 0.0;
    let n = q.len().min(q0.len()).min(q_min.len()).min(q_max.len());
    for (i, (g, dg)) in grad.iter_mut().zip(dgrad_dt.iter_mut()).take(n).enumerate() {
        let (q_star, dq_star) = reference_trajectory(q0[i], q_min[i], q_max[i], alpha, t);
        let offset = q[i] - q_star;
        h += 0.5 * beta * offset * offset;
        *g = beta * offset;
        *dg = -beta * dq_star;
    }
    h
}

/// Value of the activation-threshold cost and how many joints are beyond
/// their thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThresholdCost {
    pub value: f64,
    pub active: usize,
}

/// Joint-limit avoidance with activation thresholds (Marchand eq. 15–18;
/// Mansard eq. 28–29 with β = 1): h = β/2 Σ s_i² / Δq_i, with s_i the
/// distance beyond the threshold q̃ (0 inside), g_i = β s_i / Δq_i.
/// Writes g (n) and returns h with the number of active joints.
pub fn threshold_cost(
    q: &[f64],
    q_min: &[f64],
    q_max: &[f64],
    rho: f64,
    beta: f64,
    grad: &mut [f64],
) -> ThresholdCost {
    let mut value = 0.0;
    let mut active = 0;
    for (((g, &qi), &lo), &hi) in grad.iter_mut().zip(q).zip(q_min).zip(q_max) {
        let range = hi - lo;
        let (t_min, t_max) = activation_thresholds(lo, hi, rho);
        // eq. 17
        let s = if qi > t_max {
            qi - t_max
        } else if qi < t_min {
            qi - t_min
        } else {
            0.0
        };
        if s != 0.0 {
            active += 1;
        }
        value += 0.5 * beta * s * s / range;
        *g = beta * s / range; // eq. 18
    }
    ThresholdCost { value, active }
}

/// Determinant of the leading `n × n` block of a matrix given by `get(r, c)`,
/// by Gaussian elimination with partial pivoting on the stack (n ≤ MAX_DOF).
fn det_of(n: usize, get: impl Fn(usize, usize) -> f64) -> f64 {
    let n = n.min(MAX_DOF);
    let mut a = [[0.0f64; MAX_DOF]; MAX_DOF];
    for (r, row) in a.iter_mut().enumerate().take(n) {
        for (c, x) in row.iter_mut().enumerate().take(n) {
            *x = get(r, c);
        }
    }
    let mut det = 1.0;
    for k in 0..n {
        let mut pivot = k;
        for r in (k + 1)..n {
            if a[r][k].abs() > a[pivot][k].abs() {
                pivot = r;
            }
        }
        if a[pivot][k] == 0.0 {
            return 0.0;
        }
        if pivot != k {
            a.swap(pivot, k);
            det = -det;
        }
        let akk = a[k][k];
        det *= akk;
        let (top, bottom) = a.split_at_mut(k + 1);
        let pivot_row = &top[k];
        for row in bottom.iter_mut().take(n - k - 1) {
            let f = row[k] / akk;
            for (x, p) in row[k + 1..n].iter_mut().zip(&pivot_row[k + 1..n]) {
                *x -= f * p;
            }
        }
    }
    det
}

/// The signed singularity measure of a robot Jacobian (6 × n) given by
/// `get(r, c)`: det J when n = 6 (eq. 19); for a robot with fewer joints
/// √det(JᵀJ), and for a redundant one Yoshikawa's manipulability
/// √det(J Jᵀ); both equal |det J| for n = 6.
fn jacobian_measure(n: usize, get: impl Fn(usize, usize) -> f64) -> f64 {
    let gram = match n.cmp(&6) {
        std::cmp::Ordering::Equal => return det_of(6, get),
        std::cmp::Ordering::Less => det_of(n, |a, b| (0..6).map(|r| get(r, a) * get(r, b)).sum()),
        std::cmp::Ordering::Greater => {
            det_of(6, |a, b| (0..n).map(|c| get(a, c) * get(b, c)).sum())
        }
    };
    gram.max(0.0).sqrt()
}

/// det of a 6 × 6 robot Jacobian (√det(JᵀJ) for 6 × n, n < 6, and
/// √det(J Jᵀ) for n > 6), signed for n = 6.
pub fn jacobian_det(e_j_e: MatRef<'_, f64>) -> f64 {
    jacobian_measure(e_j_e.ncols(), |r, c| e_j_e[(r, c)])
}

/// Saturated determinant (eq. 21) on its magnitude: max(|det|, ε).
#[inline]
pub fn det_saturated(det: f64, epsilon: f64) -> f64 {
    det.abs().max(epsilon)
}

/// Kinematic singularity avoidance (eq. 19–21): h = 1 / det_sat(J(q)),
/// g_i = −sign(det) ∂det/∂q_i / det_sat².
///
/// - The value is taken from the Jacobian the tick carries (`e_j_e`, 6 × n).
/// - ∂det/∂q_i is not available from one Jacobian, so it is computed by
///   central differences of det(eJe(q ± h e_i)) on the robot model (2n
///   Jacobian evaluations on the stack, no allocation).
/// - The cost is built on |det|: for det > 0 it is exactly eq. 19–20; for
///   det < 0 the printed 1/det would drive the robot *into* the singularity.
/// - Inside the saturated band (|det| < ε) the value is 1/ε and the gradient
///   keeps the direction of ∂|det|/∂q with the saturated denominator, so the
///   robot is pushed out of a singularity it starts in (§4.1, q5 = 90°).
///
/// Writes g (n) and returns h. `Dimensions` when the model's dof differs
/// from n or `e_j_e` is not 6 × n; `NonFinite` for a non-finite Jacobian.
pub fn singularity_cost(
    robot: &dyn Robot,
    q: &[f64],
    e_j_e: MatRef<'_, f64>,
    epsilon: f64,
    step: f64,
    grad: &mut [f64],
) -> Result<f64, LawError> {
    let n = q.len();
    if n == 0 || n > MAX_DOF || robot.dof() != n || e_j_e.nrows() != 6 || e_j_e.ncols() != n {
        return Err(LawError::Dimensions);
    }
    if grad.len() < n {
        return Err(LawError::Dimensions);
    }
    if !super::mat_finite(e_j_e) {
        return Err(LawError::NonFinite);
    }
    let det = jacobian_det(e_j_e);
    let det_sat = det_saturated(det, epsilon);
    let sign = if det < 0.0 { -1.0 } else { 1.0 };
    let mut qa = [0.0; MAX_DOF];
    qa[..n].copy_from_slice(q);
    for (i, g) in grad.iter_mut().enumerate().take(n) {
        let qi = qa[i];
        qa[i] = qi + step;
        let jp = robot.e_j_e(&qa);
        qa[i] = qi - step;
        let jm = robot.e_j_e(&qa);
        qa[i] = qi;
        let dp = jacobian_measure(n, |r, c| jp[(r, c)]);
        let dm = jacobian_measure(n, |r, c| jm[(r, c)]);
        let ddet = (dp - dm) / (2.0 * step);
        // eq. 20 with the saturated determinant of eq. 21
        *g = -sign * ddet / (det_sat * det_sat);
        if !g.is_finite() {
            return Err(LawError::NonFinite);
        }
    }
    Ok(1.0 / det_sat)
}

/// The occlusion cost of one tick and where it comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OcclusionCost {
    /// V = e^{−β ‖d‖²} (Mansard eq. 30); 0 when there is no occluder.
    pub value: f64,
    /// d = x_o − x_k, normalized image coordinates.
    pub d: [f64; 2],
    /// ∇_d V = −2 β V d.
    pub grad_d: [f64; 2],
    /// Index k of the target point closest to the occluder (None without
    /// occluder or target points).
    pub closest: Option<usize>,
}

impl OcclusionCost {
    pub const NONE: Self = Self {
        value: 0.0,
        d: [0.0; 2],
        grad_d: [0.0; 2],
        closest: None,
    };
}

/// Checks an occluder view's shapes against n joints and its finiteness.
pub fn check_occluder(view: &OccluderView, n: usize) -> Result<(), LawError> {
    let k2 = view.points.len();
    let shapes = view.j_o.nrows() == 2
        && view.j_o.ncols() == n
        && k2.is_multiple_of(2)
        && view.j_points.nrows() == k2
        && (k2 == 0 || view.j_points.ncols() == n);
    if !shapes {
        return Err(LawError::Dimensions);
    }
    let finite = view.x_o.iter().all(|v| v.is_finite())
        && view.points.iter().all(|v| v.is_finite())
        && super::mat_finite(view.j_o)
        && super::mat_finite(view.j_points);
    if finite {
        Ok(())
    } else {
        Err(LawError::NonFinite)
    }
}

/// Occlusion avoidance cost (Mansard eq. 30): V = e^{−β ‖d‖²}, with d the
/// image offset from the target point closest to the occluder to the
/// occluder (the distance between the target and the occluding object).
/// Taking the closest point makes V = max_k e^{−β ‖d_k‖²}, continuous.
/// No occluder or no target point: V = 0 with zero gradient.
pub fn occlusion_cost(view: Option<&OccluderView>, beta: f64) -> OcclusionCost {
    let Some(view) = view else {
        return OcclusionCost::NONE;
    };
    let mut best: Option<(usize, f64, [f64; 2])> = None;
    for (k, p) in view.points.chunks_exact(2).enumerate() {
        let d = [view.x_o[0] - p[0], view.x_o[1] - p[1]];
        let d2 = d[0] * d[0] + d[1] * d[1];
        if best.is_none_or(|(_, b, _)| d2 < b) {
            best = Some((k, d2, d));
        }
    }
    let Some((k, d2, d)) = best else {
        return OcclusionCost::NONE;
    };
    let value = (-beta * d2).exp();
    OcclusionCost {
        value,
        d,
        grad_d: [-2.0 * beta * value * d[0], -2.0 * beta * value * d[1]],
        closest: Some(k),
    }
}

/// ∂d/∂q = J_o − J_k (2 × n), the Jacobian of the occluder-to-target offset
/// (the image Jacobians of eq. 31, L_p M J_q, of both points), into `out`.
pub fn occlusion_offset_jacobian(view: &OccluderView, k: usize, mut out: MatMut<'_, f64>) {
    let n = out.ncols().min(view.j_o.ncols()).min(view.j_points.ncols());
    let has_point = 2 * k + 1 < view.j_points.nrows();
    if out.nrows() < 2 || view.j_o.nrows() < 2 {
        return;
    }
    for r in 0..2 {
        for c in 0..n {
            let jk = if has_point {
                view.j_points[(2 * k + r, c)]
            } else {
                0.0
            };
            out[(r, c)] = view.j_o[(r, c)] - jk;
        }
    }
}

/// ∇_q V = (∂d/∂q)ᵀ ∇_d V (n), the joint-space gradient of the occlusion cost.
pub fn occlusion_gradient_q(view: Option<&OccluderView>, cost: &OcclusionCost, grad: &mut [f64]) {
    grad.fill(0.0);
    let (Some(view), Some(k)) = (view, cost.closest) else {
        return;
    };
    if 2 * k + 1 >= view.j_points.nrows() || view.j_o.nrows() < 2 {
        return;
    }
    let n = grad.len().min(view.j_o.ncols()).min(view.j_points.ncols());
    for (c, g) in grad.iter_mut().enumerate().take(n) {
        for r in 0..2 {
            let jk = view.j_points[(2 * k + r, c)];
            *g += (view.j_o[(r, c)] - jk) * cost.grad_d[r];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;
    use kinematics::Viper850;

    /// Deterministic uniform numbers in [lo, hi).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    const Q_MIN: [f64; 6] = [-2.9, -3.3, -0.5, -3.3, -2.1, -6.2];
    const Q_MAX: [f64; 6] = [2.9, 0.8, 4.4, 3.3, 2.1, 6.2];

    /// Central finite difference of `h` at `q` along every joint.
    fn numeric_gradient(q: &[f64; 6], h: impl Fn(&[f64; 6]) -> f64, step: f64) -> [f64; 6] {
        let mut g = [0.0; 6];
        for i in 0..6 {
            let (mut qp, mut qm) = (*q, *q);
            qp[i] += step;
            qm[i] -= step;
            g[i] = (h(&qp) - h(&qm)) / (2.0 * step);
        }
        g
    }

    fn assert_close(a: &[f64], b: &[f64], tol: f64, what: &str) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            let scale = 1.0 + x.abs().max(y.abs());
            assert!(
                (x - y).abs() <= tol * scale,
                "{what}: component {i}: {x} vs {y} (all: {a:?} vs {b:?})"
            );
        }
    }

    #[test]
    fn activation_thresholds_match_marchand_table_1() {
        // Table 1, q1: limits [−740, 750] mm, ρ = 0.1 → thresholds [−591, 601].
        let (lo, hi) = activation_thresholds(-740.0, 750.0, 0.1);
        assert!((lo + 591.0).abs() < 1e-9, "q̃_min = {lo}, expected −591");
        assert!((hi - 601.0).abs() < 1e-9, "q̃_max = {hi}, expected 601");
        // q2: [−750, 640] → [−611, 501] in the same table.
        let (lo, hi) = activation_thresholds(-750.0, 640.0, 0.1);
        assert!(
            (lo + 611.0).abs() < 1e-9 && (hi - 501.0).abs() < 1e-9,
            "q2 thresholds {lo}, {hi}"
        );
    }

    #[test]
    fn position_cost_gradient_matches_finite_differences_and_its_bounds() {
        let mut rng = Lcg(11);
        for _ in 0..20 {
            let q: [f64; 6] = std::array::from_fn(|i| rng.next(Q_MIN[i], Q_MAX[i]));
            let mut g = [0.0; 6];
            position_cost(&q, &Q_MIN, &Q_MAX, 0.4, &mut g);
            let num = numeric_gradient(
                &q,
                |x| position_cost(x, &Q_MIN, &Q_MAX, 0.4, &mut [0.0; 6]),
                1e-6,
            );
            assert_close(&g, &num, 1e-7, "position cost gradient (eq. 9)");
            assert!(
                g.iter().all(|x| x.abs() <= 0.2 + 1e-12),
                "g_i ∈ [−β/2, β/2] inside the limits: {g:?}"
            );
        }
    }

    #[test]
    fn velocity_cost_gradient_matches_finite_differences_in_q_and_t() {
        let mut rng = Lcg(12);
        let q0: [f64; 6] = std::array::from_fn(|i| rng.next(Q_MIN[i], Q_MAX[i]));
        for _ in 0..20 {
            let q: [f64; 6] = std::array::from_fn(|i| rng.next(Q_MIN[i], Q_MAX[i]));
            let t = rng.next(0.0, 5.0);
            let (mut g, mut dg) = ([0.0; 6], [0.0; 6]);
            velocity_cost(&q, &q0, &Q_MIN, &Q_MAX, 1.5, 0.4, t, &mut g, &mut dg);
            let cost_at = |x: &[f64; 6], t: f64| {
                velocity_cost(
                    x,
                    &q0,
                    &Q_MIN,
                    &Q_MAX,
                    1.5,
                    0.4,
                    t,
                    &mut [0.0; 6],
                    &mut [0.0; 6],
                )
            };
            let num = numeric_gradient(&q, |x| cost_at(x, t), 1e-6);
            assert_close(&g, &num, 1e-7, "velocity cost gradient (eq. 13)");
            // ∂g/∂t by central differences of g in t.
            let dt = 1e-6;
            let (mut gp, mut gm) = ([0.0; 6], [0.0; 6]);
            velocity_cost(
                &q,
                &q0,
                &Q_MIN,
                &Q_MAX,
                1.5,
                0.4,
                t + dt,
                &mut gp,
                &mut [0.0; 6],
            );
            velocity_cost(
                &q,
                &q0,
                &Q_MIN,
                &Q_MAX,
                1.5,
                0.4,
                t - dt,
                &mut gm,
                &mut [0.0; 6],
            );
            let num_dt: Vec<f64> = gp
                .iter()
                .zip(&gm)
                .map(|(a, b)| (a - b) / (2.0 * dt))
                .collect();
            assert_close(&dg, &num_dt, 1e-6, "∂g/∂t (eq. 14)");
        }
    }

    #[test]
    fn reference_trajectory_solves_equation_10_from_q0() {
        let (q0, lo, hi, alpha) = (0.7, -1.0, 2.0, 2.0);
        let (start, _) = reference_trajectory(q0, lo, hi, alpha, 0.0);
        assert!((start - q0).abs() < 1e-15, "q*(0) = q0, got {start}");
        for t in [0.1, 1.0, 3.0] {
            let (q_star, dq_star) = reference_trajectory(q0, lo, hi, alpha, t);
            let rhs = -alpha * (q_star - 0.5) / 3.0;
            assert!(
                (dq_star - rhs).abs() < 1e-14,
                "eq. 10 at t = {t}: {dq_star} vs {rhs}"
            );
            let (qp, _) = reference_trajectory(q0, lo, hi, alpha, t + 1e-6);
            let (qm, _) = reference_trajectory(q0, lo, hi, alpha, t - 1e-6);
            assert!(
                ((qp - qm) / 2e-6 - dq_star).abs() < 1e-8,
                "q̇* is the derivative of q*"
            );
        }
        let (late, _) = reference_trajectory(q0, lo, hi, alpha, 100.0);
        assert!(
            (late - 0.5).abs() < 1e-9,
            "q* tends to q_end = 0.5, got {late}"
        );
    }

    #[test]
    fn threshold_cost_gradient_matches_finite_differences_and_is_zero_inside() {
        let mut rng = Lcg(13);
        for _ in 0..40 {
            let q: [f64; 6] = std::array::from_fn(|i| rng.next(Q_MIN[i], Q_MAX[i]));
            let mut g = [0.0; 6];
            let c = threshold_cost(&q, &Q_MIN, &Q_MAX, 0.1, 0.4, &mut g);
            let num = numeric_gradient(
                &q,
                |x| threshold_cost(x, &Q_MIN, &Q_MAX, 0.1, 0.4, &mut [0.0; 6]).value,
                1e-7,
            );
            assert_close(&g, &num, 1e-6, "threshold cost gradient (eq. 18)");
            let outside = (0..6)
                .filter(|&i| {
                    let (lo, hi) = activation_thresholds(Q_MIN[i], Q_MAX[i], 0.1);
                    q[i] < lo || q[i] > hi
                })
                .count();
            assert_eq!(
                c.active, outside,
                "active joints are those beyond the thresholds"
            );
        }
        let mid: [f64; 6] = std::array::from_fn(|i| q_end(Q_MIN[i], Q_MAX[i]));
        let mut g = [1.0; 6];
        let c = threshold_cost(&mid, &Q_MIN, &Q_MAX, 0.1, 0.4, &mut g);
        assert_eq!(
            (c.value, c.active),
            (0.0, 0),
            "no cost in the middle of the ranges"
        );
        assert!(
            g.iter().all(|&x| x == 0.0),
            "zero gradient inside the thresholds: {g:?}"
        );
    }

    #[test]
    fn threshold_cost_by_hand_beyond_the_upper_threshold() {
        // Δq = 1490, q̃_max = 601, q = 740 → s = 139, h = β/2 s²/Δq, g = β s/Δq.
        let mut g = [0.0];
        let c = threshold_cost(&[740.0], &[-740.0], &[750.0], 0.1, 0.4, &mut g);
        assert!(
            (c.value - 0.2 * 139.0 * 139.0 / 1490.0).abs() < 1e-12,
            "h = {}",
            c.value
        );
        assert!((g[0] - 0.4 * 139.0 / 1490.0).abs() < 1e-15, "g = {}", g[0]);
        assert_eq!(c.active, 1, "one joint beyond its threshold");
    }

    #[test]
    fn determinant_of_a_known_matrix_is_exact() {
        // Permuted diagonal: det = −(2·3·4·5·6·7) after one swap.
        let a = Mat::<f64>::from_fn(6, 6, |r, c| {
            let p = [1, 0, 2, 3, 4, 5][r];
            if c == p {
                (r + 2) as f64
            } else {
                0.0
            }
        });
        assert!(
            (jacobian_det(a.as_ref()) + 5040.0).abs() < 1e-9,
            "det = {}",
            jacobian_det(a.as_ref())
        );
        let b = Mat::<f64>::from_fn(6, 2, |r, c| if r == c { 3.0 } else { 0.0 });
        assert!(
            (jacobian_det(b.as_ref()) - 9.0).abs() < 1e-12,
            "√det(JᵀJ) = 3·3 for 6 × 2"
        );
    }

    fn viper_e_j_e(robot: &Viper850, q: &[f64; 6]) -> Mat<f64> {
        let mut qa = [0.0; MAX_DOF];
        qa[..6].copy_from_slice(q);
        let j = robot.e_j_e(&qa);
        Mat::from_fn(6, 6, |r, c| j[(r, c)])
    }

    #[test]
    fn singularity_cost_gradient_matches_finite_differences_on_the_viper() {
        let robot = Viper850::default();
        let mut rng = Lcg(14);
        let (eps, step) = (1e-4, 1e-6);
        let mut checked = 0;
        while checked < 8 {
            let q: [f64; 6] = std::array::from_fn(|_| rng.next(-1.5, 1.5));
            let j = viper_e_j_e(&robot, &q);
            if jacobian_det(j.as_ref()).abs() < 10.0 * eps {
                continue;
            }
            let mut g = [0.0; 6];
            let h =
                singularity_cost(&robot, &q, j.as_ref(), eps, step, &mut g).expect("valid input");
            let cost_at = |x: &[f64; 6]| {
                1.0 / det_saturated(jacobian_det(viper_e_j_e(&robot, x).as_ref()), eps)
            };
            assert!((h - cost_at(&q)).abs() < 1e-12 * h, "h = 1/|det| (eq. 19)");
            let num = numeric_gradient(&q, cost_at, 1e-5);
            assert_close(&g, &num, 1e-4, "singularity cost gradient (eq. 20)");
            checked += 1;
        }
    }

    #[test]
    fn singularity_cost_is_finite_and_saturated_at_the_viper_wrist_singularity() {
        let robot = Viper850::default();
        let q = [0.3, -0.8, 2.0, 0.4, 0.0, 0.2]; // q5 = 0: joints 4 and 6 aligned
        let j = viper_e_j_e(&robot, &q);
        let det = jacobian_det(j.as_ref());
        assert!(det.abs() < 1e-12, "det eJe ≈ 0 at q5 = 0, got {det}");
        let eps = 1e-3;
        let mut g = [0.0; 6];
        let h = singularity_cost(&robot, &q, j.as_ref(), eps, 1e-6, &mut g).expect("valid input");
        assert!(
            (h - 1.0 / eps).abs() < 1e-9,
            "h saturates at 1/ε = {}, got {h}",
            1.0 / eps
        );
        assert!(
            g.iter().all(|x| x.is_finite()),
            "finite gradient in the singularity: {g:?}"
        );
        assert!(
            g[4].abs() > 1.0,
            "the gradient pushes q5 out of the singularity: {g:?}"
        );
        // Moving against the gradient increases |det|.
        let mut q_next = q;
        for (qi, gi) in q_next.iter_mut().zip(&g) {
            *qi -= 1e-6 * gi;
        }
        let det_next = jacobian_det(viper_e_j_e(&robot, &q_next).as_ref());
        assert!(
            det_next.abs() > det.abs(),
            "a descent step leaves the singularity: {det_next}"
        );
    }

    #[test]
    fn singularity_cost_refuses_a_model_of_another_size() {
        let robot = Viper850::default();
        let j = Mat::<f64>::identity(6, 3);
        let mut g = [0.0; 3];
        let out = singularity_cost(&robot, &[0.0; 3], j.as_ref(), 1e-3, 1e-6, &mut g);
        assert_eq!(
            out,
            Err(LawError::Dimensions),
            "a 6-joint model cannot differentiate a 3-joint Jacobian"
        );
    }

    /// A linear image model around q0: x(q) = x(q0) + J (q − q0), for the
    /// occluder and two target points.
    struct LinearScene {
        q0: [f64; 6],
        x_o0: [f64; 2],
        points0: [f64; 4],
        j_o: Mat<f64>,
        j_points: Mat<f64>,
    }

    impl LinearScene {
        fn at(&self, q: &[f64; 6]) -> ([f64; 2], [f64; 4]) {
            let dq: Vec<f64> = q.iter().zip(&self.q0).map(|(a, b)| a - b).collect();
            let x_o = std::array::from_fn(|r| {
                self.x_o0[r] + (0..6).map(|c| self.j_o[(r, c)] * dq[c]).sum::<f64>()
            });
            let points = std::array::from_fn(|r| {
                self.points0[r] + (0..6).map(|c| self.j_points[(r, c)] * dq[c]).sum::<f64>()
            });
            (x_o, points)
        }

        fn view<'a>(&'a self, x_o: [f64; 2], points: &'a [f64]) -> OccluderView<'a> {
            OccluderView {
                x_o,
                j_o: self.j_o.as_ref(),
                points,
                j_points: self.j_points.as_ref(),
            }
        }
    }

    #[test]
    fn occlusion_cost_gradient_matches_finite_differences() {
        let mut rng = Lcg(15);
        for _ in 0..10 {
            let scene = LinearScene {
                q0: std::array::from_fn(|_| rng.next(-1.0, 1.0)),
                x_o0: [rng.next(-0.1, 0.1), rng.next(-0.1, 0.1)],
                points0: std::array::from_fn(|_| rng.next(-0.2, 0.2)),
                j_o: Mat::from_fn(2, 6, |_, _| rng.next(-1.0, 1.0)),
                j_points: Mat::from_fn(4, 6, |_, _| rng.next(-1.0, 1.0)),
            };
            let beta = 20.0;
            let (x_o, points) = scene.at(&scene.q0);
            let view = scene.view(x_o, &points);
            let cost = occlusion_cost(Some(&view), beta);
            let mut g = [0.0; 6];
            occlusion_gradient_q(Some(&view), &cost, &mut g);
            let cost_at = |q: &[f64; 6]| {
                let (x_o, points) = scene.at(q);
                occlusion_cost(Some(&scene.view(x_o, &points)), beta).value
            };
            assert!(
                (cost.value - cost_at(&scene.q0)).abs() < 1e-15,
                "same value both ways"
            );
            let num = numeric_gradient(&scene.q0, cost_at, 1e-7);
            assert_close(
                &g,
                &num,
                1e-6,
                "occlusion cost gradient (eq. 30 through ∂d/∂q)",
            );
        }
    }

    #[test]
    fn occlusion_cost_by_hand_uses_the_closest_target_point() {
        let j_o = Mat::<f64>::zeros(2, 6);
        let j_points = Mat::<f64>::zeros(4, 6);
        let points = [0.5, 0.5, 0.1, 0.0];
        let view = OccluderView {
            x_o: [0.0, 0.0],
            j_o: j_o.as_ref(),
            points: &points,
            j_points: j_points.as_ref(),
        };
        let c = occlusion_cost(Some(&view), 10.0);
        assert_eq!(c.closest, Some(1), "(0.1, 0) is closer than (0.5, 0.5)");
        assert!(
            (c.value - (-0.1f64).exp()).abs() < 1e-15,
            "V = e^{{−10·0.01}}, got {}",
            c.value
        );
        assert!(
            (c.grad_d[0] - 2.0 * 10.0 * c.value * 0.1).abs() < 1e-15,
            "∇_d V = −2βV d with d = (−0.1, 0)"
        );
    }

    #[test]
    fn no_occluder_means_zero_cost_and_zero_gradient() {
        let c = occlusion_cost(None, 10.0);
        assert_eq!(c, OcclusionCost::NONE, "no occluder, no cost");
        let mut g = [5.0; 6];
        occlusion_gradient_q(None, &c, &mut g);
        assert!(
            g.iter().all(|&x| x == 0.0),
            "zero gradient without occluder: {g:?}"
        );
    }
}
