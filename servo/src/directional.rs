//! `directional`: directional redundancy, Mansard & Chaumette 2005. The
//! secondary command z may use, beside the null space of J, every direction
//! of the SVD basis of J along which it does not increase the main-task
//! error beyond what the main term leaves (condition (9)):
//!
//! dq = J⁺ de + P_z z (eq. 23),  P_z = V P̃_z Vᵀ (eq. 22),  de = −λ e,
//!
//! with P̃_z = diag(p_i(z)) (eq. 21) from the per-component free space (eq. 18–20).
//! z is the artificial force of §IV-B (eq. 27) of the selected cost: joint
//! limits (eq. 28–29, Φ = q) and/or occlusion (eq. 30–31, Φ = image offset).
//! With e = 0 (or z in the null space) the operator is the classical
//! projector I − J⁺J (eq. 7, 24).
//!
//! | symbol | meaning |
//! |---|---|
//! | J = U Σ Vᵀ | task Jacobian (interaction-matrix choice as `classic`), σ_i its singular values |
//! | e, de = −λ e | task error and its specified variation |
//! | T | horizon (s) of the step over which condition (9) is enforced: dq = q̇ T, de = −λ e T |
//! | ẽ = Uᵀe, z̃ = Vᵀz | the error and the secondary command in the SVD bases |
//! | a_i = ẽ_i + d̃e_i = (1 − λT) ẽ_i | component i of the error the main term leaves |
//! | y_i = T σ_i z̃_i | change of that component caused by z over T |
//! | p_i | per-direction coefficient of P̃_z (eq. 21) |
//! | ρ | activation thresholds of the joint cost (eq. 28) |
//! | β | sharpness of the occlusion cost e^{−β d²} (eq. 30) |
//!
//! Differentials: the paper writes dq = q̇ dt, de = ė dt (eq. 3) and bounds
//! the error reached after one step. This law outputs a velocity, so the
//! step is the parameter `horizon` T. In the linearised model the bound then
//! holds for every step length up to T: a_i and y_i of opposite signs with
//! |y_i| ≤ 2|a_i| keep |ẽ_i(τ)| ≤ |(1 − λτ) ẽ_i| for τ ∈ [0, T]. Use λT < 1.

use super::classic::{select_jacobian, InteractionSource};
use super::costs;
use super::linalg::Svd;
use super::{
    check_input, norm, ControlLaw, Dims, LawError, ParamSpec, ParamTable, TickInput, TickReport,
    MAX_DOF,
};
use faer::{Mat, MatRef};

pub const NAME: &str = "directional";

/// Which cost produces the secondary command z.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DirectionalCost {
    /// z = −k_joint ∇V_joint (eq. 27 with Φ = q, eq. 28–29).
    JointLimits,
    /// z = −k_occlusion (∂d/∂q)⁺ ∇_d V_occ (eq. 27, 30–31).
    Occlusion,
    /// The sum of both forces.
    Both,
}

impl DirectionalCost {
    pub const CHOICES: &'static [&'static str] = &["joint_limits", "occlusion", "both"];

    pub fn from_index(i: usize) -> Self {
        match i {
            1 => Self::Occlusion,
            2 => Self::Both,
            _ => Self::JointLimits,
        }
    }

    fn joints(self) -> bool {
        matches!(self, Self::JointLimits | Self::Both)
    }

    fn occlusion(self) -> bool {
        matches!(self, Self::Occlusion | Self::Both)
    }
}

/// Coefficient p_i of P̃_z for one direction of the SVD basis (eq. 19–21):
/// `a` = ẽ_i + d̃e_i, `y` = σ_i z̃_i (over the horizon). The free interval of
/// y is the solution set of eq. 18, y (2a + y) ≤ 0: [−2a, 0] for a > 0,
/// [0, −2a] for a < 0, {0} for a = 0.
///
/// - y in the free interval → 1 (z passes unchanged);
/// - y of the sign of a (it would increase |a + y|) → 0;
/// - y of the opposite sign beyond −2a → −2a / y, the closest free value.
///
/// The printed eq. 20–21 state the two zero cases with the sign of a
/// inverted (e.g. "σ_i z_i > 0 and ẽ_i + d̃e_i < 0"), which contradicts eq.
/// 18–19 (y > 0 is free exactly when a < 0); eq. 18 is followed here. The
/// product p_i z̃_i does not depend on p_i when z̃_i = 0; p_i is then 1 when
/// the direction has a free interval (a ≠ 0) and 0 otherwise, so that the
/// operator with e = 0 is exactly I − J⁺J.
#[inline]
pub fn free_space_coefficient(a: f64, y: f64) -> f64 {
    if a == 0.0 || a * y > 0.0 {
        0.0
    } else if y.abs() <= 2.0 * a.abs() {
        1.0
    } else {
        -2.0 * a / y
    }
}

/// Ranks of one directional projection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DirectionalStep {
    /// Numerical rank r of J.
    pub task_rank: usize,
    /// Rank of P_z: the n − r null directions plus the r directions of the
    /// SVD basis with p_i > 0.
    pub free_directions: usize,
}

/// The non-linear projection operator of §III with its workspace.
pub struct DirectionalProjector {
    svd: Svd,
    /// P_z (eq. 22) of the last step, n × n.
    p_z: Mat<f64>,
    /// p_i of the last step for the r range directions.
    p: [f64; MAX_DOF],
    n: usize,
    rank: usize,
}

impl DirectionalProjector {
    /// Workspace for tasks of up to `max_task` rows and `dof` joints.
    pub fn new(max_task: usize, dof: usize) -> Self {
        Self {
            svd: Svd::new(max_task, dof),
            p_z: Mat::zeros(dof.max(1), dof.max(1)),
            p: [0.0; MAX_DOF],
            n: 0,
            rank: 0,
        }
    }

    /// Allocates faer's per-thread buffers now (call on the loop's thread).
    pub fn warm_up(&mut self) {
        self.svd.warm_up();
    }

    /// P_z of the last step (n × n), as a matrix: z ↦ P_z z with this z.
    pub fn projector(&self) -> MatRef<'_, f64> {
        self.p_z.as_ref().submatrix(0, 0, self.n, self.n)
    }

    /// p_i (eq. 21) of the last step for the r directions of the range of J.
    pub fn coefficients(&self) -> &[f64] {
        &self.p[..self.rank]
    }

    /// One step: `dq1` = J⁺ de with de = −λ e (eq. 2/3, per second), and
    /// `dq2` = P_z z (eq. 21–23). `j` is m × n, `e` m, `z`, `dq1`, `dq2` n.
    /// Allocates nothing.
    #[allow(clippy::too_many_arguments)]
    pub fn project(
        &mut self,
        j: MatRef<'_, f64>,
        e: &[f64],
        lambda: f64,
        horizon: f64,
        rcond: f64,
        z: &[f64],
        dq1: &mut [f64],
        dq2: &mut [f64],
    ) -> Result<DirectionalStep, LawError> {
        let (m, n) = j.shape();
        if n == 0
            || n > MAX_DOF
            || n > self.p_z.nrows()
            || e.len() != m
            || z.len() != n
            || dq1.len() < n
            || dq2.len() < n
        {
            return Err(LawError::Dimensions);
        }
        if !z.iter().all(|v| v.is_finite()) || !lambda.is_finite() || !horizon.is_finite() {
            return Err(LawError::NonFinite);
        }
        self.n = n;
        dq1[..n].fill(0.0);
        dq2[..n].copy_from_slice(z);
        let r = if m == 0 {
            0
        } else {
            self.svd.decompose(j).map_err(|_| LawError::Svd)?;
            self.svd.rank(rcond)
        };
        self.rank = r;
        let mut free = n - r;
        // P_z = I − Σ_{i<r} (1 − p_i) v_i v_iᵀ: the null directions keep p = 1.
        let mut p_z = self.p_z.as_mut().submatrix_mut(0, 0, n, n);
        for c in 0..n {
            for row in 0..n {
                p_z[(row, c)] = if row == c { 1.0 } else { 0.0 };
            }
        }
        if r == 0 {
            return Ok(DirectionalStep {
                task_rank: 0,
                free_directions: free,
            });
        }
        let (u, v, s) = (self.svd.u(), self.svd.v(), self.svd.singular_values());
        for i in 0..r {
            let e_t: f64 = (0..m).map(|row| u[(row, i)] * e[row]).sum(); // ẽ_i = u_iᵀ e
            let z_t: f64 = (0..n).map(|row| v[(row, i)] * z[row]).sum(); // z̃_i = v_iᵀ z
            let sigma = s[i];
            // eq. 2/3: dq1 = V Σ⁺ Uᵀ (−λ e)
            let c1 = -lambda * e_t / sigma;
            for (row, x) in dq1[..n].iter_mut().enumerate() {
                *x += v[(row, i)] * c1;
            }
            // eq. 13–21 in the SVD basis, over the horizon T
            let a = e_t - lambda * horizon * e_t;
            let y = horizon * sigma * z_t;
            let p = free_space_coefficient(a, y);
            self.p[i] = p;
            if p > 0.0 {
                free += 1;
            }
            let cut = 1.0 - p;
            if cut != 0.0 {
                for (row, x) in dq2[..n].iter_mut().enumerate() {
                    *x -= v[(row, i)] * cut * z_t;
                }
                for c in 0..n {
                    for row in 0..n {
                        p_z[(row, c)] -= cut * v[(row, i)] * v[(c, i)];
                    }
                }
            }
        }
        Ok(DirectionalStep {
            task_rank: r,
            free_directions: free,
        })
    }
}

const LAMBDA: usize = 0;
const INTERACTION: usize = 1;
const RCOND: usize = 2;
const HORIZON: usize = 3;
const COST: usize = 4;
const RHO: usize = 5;
const K_JOINT: usize = 6;
const BETA: usize = 7;
const K_OCCLUSION: usize = 8;

const SPECS: &[ParamSpec] = &[
    ParamSpec::real("lambda", "1/s", "gain λ of de = −λ e", 0.5, 0.0, 20.0),
    ParamSpec::choice(
        "interaction",
        "interaction matrix at the current features, the desired ones, or their mean",
        0,
        InteractionSource::CHOICES,
    ),
    ParamSpec::real(
        "rcond",
        "",
        "singular values below rcond·σ_max are treated as zero (null directions)",
        1e-6,
        1e-12,
        0.1,
    ),
    ParamSpec::real(
        "horizon",
        "s",
        "step T over which the free-space condition (9) holds: de = −λ e T; keep λT < 1",
        0.5,
        1e-3,
        10.0,
    ),
    ParamSpec::choice(
        "cost",
        "secondary cost: joint limits (eq. 29), occlusion (eq. 30) or both",
        2,
        DirectionalCost::CHOICES,
    ),
    ParamSpec::real(
        "rho",
        "",
        "activation thresholds of the joint cost at ρ·range inside each limit (eq. 28)",
        0.1,
        0.0,
        0.5,
    ),
    ParamSpec::real(
        "k_joint",
        "rad/s",
        "gain of the joint-limit force z = −k_joint ∇V_joint (eq. 27)",
        1.0,
        0.0,
        1000.0,
    ),
    ParamSpec::real(
        "beta",
        "",
        "β of the occlusion cost e^{−β d²}, d in normalized image units (eq. 30)",
        50.0,
        0.0,
        1e6,
    ),
    ParamSpec::real(
        "k_occlusion",
        "rad/s",
        "gain of the occlusion force z = −k (∂d/∂q)⁺ ∇_d V (eq. 31)",
        0.05,
        0.0,
        1000.0,
    ),
];

/// The pieces of the last step, for telemetry and tests.
#[derive(Debug, Clone, Copy)]
pub struct DirectionalTerms<'a> {
    /// J⁺ de.
    pub primary: &'a [f64],
    /// P_z z.
    pub secondary: &'a [f64],
    /// The secondary command z before projection.
    pub z: &'a [f64],
    /// P_z (n × n).
    pub projector: MatRef<'a, f64>,
}

/// The directional-redundancy law with its preallocated workspace.
pub struct DirectionalLaw {
    params: ParamTable,
    dims: Dims,
    projector: DirectionalProjector,
    j_buf: Mat<f64>,
    /// SVD of the 2 × n occlusion offset Jacobian for eq. 31.
    occ_svd: Svd,
    occ_j: Mat<f64>,
    grad: [f64; MAX_DOF],
    force: [f64; MAX_DOF],
    z: [f64; MAX_DOF],
    dq1: [f64; MAX_DOF],
    dq2: [f64; MAX_DOF],
    n: usize,
}

impl DirectionalLaw {
    pub fn new(dims: Dims) -> Self {
        Self {
            params: ParamTable::new(SPECS),
            dims,
            projector: DirectionalProjector::new(dims.max_task, dims.dof),
            j_buf: Mat::zeros(dims.max_task.max(1), dims.dof.max(1)),
            occ_svd: Svd::new(2, dims.dof),
            occ_j: Mat::zeros(2, dims.dof.max(1)),
            grad: [0.0; MAX_DOF],
            force: [0.0; MAX_DOF],
            z: [0.0; MAX_DOF],
            dq1: [0.0; MAX_DOF],
            dq2: [0.0; MAX_DOF],
            n: 0,
        }
    }

    /// Allocates faer's per-thread buffers now (call on the loop's thread).
    pub fn warm_up(&mut self) {
        self.projector.warm_up();
        self.occ_svd.warm_up();
    }

    /// Primary term, projected secondary term, z and P_z of the last step.
    pub fn terms(&self) -> DirectionalTerms<'_> {
        DirectionalTerms {
            primary: &self.dq1[..self.n],
            secondary: &self.dq2[..self.n],
            z: &self.z[..self.n],
            projector: self.projector.projector(),
        }
    }

    /// Writes z (n) for the selected cost; returns (cost value, active count).
    fn secondary_command(&mut self, input: &TickInput) -> Result<(f64, u32), LawError> {
        let cost = DirectionalCost::from_index(self.params.choice(COST));
        let robot = &input.robot;
        let n = robot.q.len();
        let z = &mut self.z[..n];
        z.fill(0.0);
        let mut value = 0.0;
        let mut active = 0u32;
        if cost.joints() {
            costs::check_limits(robot.q_min, robot.q_max)?;
            let grad = &mut self.grad[..n];
            // eq. 29 (Marchand eq. 16 with β = 1); Φ = q so eq. 27 is −∇V.
            let c = costs::threshold_cost(
                robot.q,
                robot.q_min,
                robot.q_max,
                self.params.get(RHO),
                1.0,
                grad,
            );
            let k = self.params.get(K_JOINT);
            for (zi, gi) in z.iter_mut().zip(grad.iter()) {
                *zi -= k * gi;
            }
            value += c.value;
            active += c.active as u32;
        }
        if cost.occlusion() {
            if let Some(view) = input.occluder.as_ref() {
                costs::check_occluder(view, n)?;
                let c = costs::occlusion_cost(Some(view), self.params.get(BETA));
                value += c.value;
                if let Some(k) = c.closest {
                    active += 1;
                    let mut j_d = self.occ_j.as_mut().submatrix_mut(0, 0, 2, n);
                    costs::occlusion_offset_jacobian(view, k, j_d.as_mut());
                    self.occ_svd
                        .decompose(self.occ_j.as_ref().submatrix(0, 0, 2, n))
                        .map_err(|_| LawError::Svd)?;
                    // eq. 27/31: F = −(∂d/∂q)⁺ ∇_d V
                    let minus_grad = [-c.grad_d[0], -c.grad_d[1]];
                    let force = &mut self.force[..n];
                    self.occ_svd
                        .solve(self.params.get(RCOND), &minus_grad, force);
                    let gain = self.params.get(K_OCCLUSION);
                    for (zi, fi) in z.iter_mut().zip(force.iter()) {
                        *zi += gain * fi;
                    }
                }
            }
        }
        Ok((value, active))
    }
}

impl ControlLaw for DirectionalLaw {
    name_and_params!();

    fn compute(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        check_input(input, &self.dims)?;
        let n = input.robot.q.len();
        if n > MAX_DOF || dq.len() < n {
            return Err(LawError::Dimensions);
        }
        self.n = n;
        let lambda = self.params.get(LAMBDA);
        let (cost_value, active) = self.secondary_command(input)?;
        let source = InteractionSource::from_index(self.params.choice(INTERACTION));
        let t = &input.task;
        let j = select_jacobian(source, t.j, t.j_desired, &mut self.j_buf);
        let step = self.projector.project(
            j,
            t.e,
            lambda,
            self.params.get(HORIZON),
            self.params.get(RCOND),
            &self.z[..n],
            &mut self.dq1[..n],
            &mut self.dq2[..n],
        )?;
        // eq. 23
        for ((out, a), b) in dq[..n].iter_mut().zip(&self.dq1[..n]).zip(&self.dq2[..n]) {
            *out = a + b;
        }
        dq[n..].fill(0.0);
        Ok(TickReport {
            error_norm: norm(t.e),
            lambda,
            secondary_cost: cost_value,
            task_rank: step.task_rank as u32,
            projector_rank: step.free_directions as u32,
            active_constraints: active,
            alpha: 1.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::{ConstraintKind, Constraints, OccluderView, RobotState, Task};
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use proptest::prelude::*;

    static KINDS: [ConstraintKind; 0] = [];

    fn input<'a>(
        e: &'a [f64],
        j: MatRef<'a, f64>,
        q: &'a [f64],
        q_min: &'a [f64],
        q_max: &'a [f64],
        occluder: Option<OccluderView<'a>>,
    ) -> TickInput<'a> {
        TickInput {
            time_s: 0.0,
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
                e_j_e: MatRef::from_row_major_slice(&[], 0, q.len()),
            },
            constraints: Constraints {
                s: &[],
                lower: &[],
                upper: &[],
                kind: &KINDS,
                j: MatRef::from_row_major_slice(&[], 0, q.len()),
            },
            occluder,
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

    #[test]
    fn free_space_coefficient_follows_equation_18() {
        assert_eq!(
            free_space_coefficient(1.0, -0.5),
            1.0,
            "decreasing within the interval passes"
        );
        assert_eq!(
            free_space_coefficient(1.0, 0.5),
            0.0,
            "increasing the component is cut"
        );
        assert_eq!(
            free_space_coefficient(-1.0, -0.5),
            0.0,
            "increasing |a| from below is cut"
        );
        assert_eq!(
            free_space_coefficient(-1.0, 1.5),
            1.0,
            "y ∈ [0, −2a] passes"
        );
        assert!(
            (free_space_coefficient(1.0, -4.0) - 0.5).abs() < 1e-15,
            "clipped to y = −2a"
        );
        assert_eq!(
            free_space_coefficient(0.0, 1.0),
            0.0,
            "no free interval when a = 0"
        );
        assert_eq!(
            free_space_coefficient(0.0, 0.0),
            0.0,
            "a = 0: the direction is constrained"
        );
    }

    /// J = [[2,0,0],[0,1,0]], e = (1, −1), λ = 0.5, T = 0.5, limits [−1, 1],
    /// ρ = 0.1 (thresholds ±0.8), q = (0.9, 0.85, −0.9).
    /// ∇V = d/Δq = (0.05, 0.025, −0.05), z = −k ∇V.
    /// J⁺ de = −0.5 (0.5, −1, 0) = (−0.25, 0.5, 0).
    /// a = (1 − λT) ẽ = (0.75, −0.75); y = T σ z̃.
    #[test]
    fn directional_equations_20_to_23_one_step_by_hand() {
        let j = Mat::<f64>::from_fn(2, 3, |r, c| if r == c { [2.0, 1.0][r] } else { 0.0 });
        let e = [1.0, -1.0];
        let q = [0.9, 0.85, -0.9];
        let (lo, hi) = ([-1.0; 3], [1.0; 3]);
        let mut law = DirectionalLaw::new(Dims::default_6dof());
        law.params_mut()
            .set_choice("cost", "joint_limits")
            .expect("known choice");
        law.params_mut().set("lambda", 0.5).expect("in range");
        law.params_mut().set("horizon", 0.5).expect("in range");

        // k = 1: z = (−0.05, −0.025, 0.05). y1 = 0.5·2·(−0.05) = −0.05 ∈ [−1.5, 0] → p1 = 1;
        // y2 = 0.5·1·(−0.025) < 0 with a2 < 0 → p2 = 0; direction 3 is null → 1.
        let mut dq = [0.0; 3];
        let rep = law
            .compute(&input(&e, j.as_ref(), &q, &lo, &hi, None), &mut dq)
            .expect("valid input");
        assert_all_close(
            &dq,
            &[-0.3, 0.5, 0.05],
            1e-12,
            "dq = J⁺de + P_z z with p = (1, 0, 1)",
        );
        assert_eq!(rep.task_rank, 2, "J has rank 2");
        assert_eq!(
            rep.projector_rank, 2,
            "directions 1 and 3 are free, the classical projector has 1"
        );
        assert!(
            (rep.secondary_cost - 0.005625).abs() < 1e-15,
            "V = ½ Σ d²/Δq = 0.005625"
        );
        assert_eq!(
            rep.active_constraints, 3,
            "three joints beyond their thresholds"
        );
        assert_eq!(rep.alpha, 1.0, "α unused");

        // k = 100: z = (−5, −2.5, 5). y1 = −5 beyond −2a1 = −1.5 → p1 = −2·0.75/(−5) = 0.3,
        // P_z z = (−1.5, 0, 5): the first error component goes from 0.75 to −0.75.
        law.params_mut().set("k_joint", 100.0).expect("in range");
        let rep = law
            .compute(&input(&e, j.as_ref(), &q, &lo, &hi, None), &mut dq)
            .expect("valid input");
        assert_all_close(&dq, &[-1.75, 0.5, 5.0], 1e-12, "p1 = 0.3 clips z̃_1 to −1.5");
        assert_eq!(rep.projector_rank, 2, "a clipped direction is still free");
        let p = law.projector.coefficients();
        assert!(
            (p[0] - 0.3).abs() < 1e-12 && p[1] == 0.0,
            "p = {p:?}, expected (0.3, 0)"
        );
    }

    #[test]
    fn occlusion_force_pushes_the_occluder_away_from_the_target() {
        // Occluder image moves with q1 and q2, the target point is fixed: d = x_o − x_k.
        let j_o = Mat::<f64>::from_fn(2, 6, |r, c| if r == c { 1.0 } else { 0.0 });
        let j_points = Mat::<f64>::zeros(2, 6);
        let points = [0.0, 0.0];
        let view = OccluderView {
            x_o: [0.05, 0.0],
            j_o: j_o.as_ref(),
            points: &points,
            j_points: j_points.as_ref(),
        };
        // Main task on joints 4..6 only: occlusion directions are in the null space.
        let j = Mat::<f64>::from_fn(3, 6, |r, c| if c == r + 3 { 1.0 } else { 0.0 });
        let e = [0.1, 0.0, -0.1];
        let q = [0.0; 6];
        let (lo, hi) = ([-3.0; 6], [3.0; 6]);
        let mut law = DirectionalLaw::new(Dims::default_6dof());
        law.params_mut()
            .set_choice("cost", "occlusion")
            .expect("known choice");
        let mut dq = [0.0; 6];
        let rep = law
            .compute(&input(&e, j.as_ref(), &q, &lo, &hi, Some(view)), &mut dq)
            .expect("valid input");
        let v = (-50.0f64 * 0.0025).exp();
        // F = −J_d⁺ ∇_d V = 2βV d = (100 V·0.05, 0), z = 0.05 F.
        let expected = 0.05 * 2.0 * 50.0 * v * 0.05;
        assert!(
            (dq[0] - expected).abs() < 1e-12,
            "q̇1 = {}, expected {expected}",
            dq[0]
        );
        assert!(
            dq[1].abs() < 1e-15,
            "no motion along y of the image: {dq:?}"
        );
        assert!((rep.secondary_cost - v).abs() < 1e-15, "V = e^{{−β d²}}");
        assert_eq!(rep.active_constraints, 1, "one occluder");
    }

    #[test]
    fn without_occluder_the_occlusion_cost_adds_nothing() {
        let j = Mat::<f64>::from_fn(2, 6, |r, c| if r == c { 1.0 } else { 0.0 });
        let e = [0.1, 0.2];
        let q = [0.0; 6];
        let (lo, hi) = ([-3.0; 6], [3.0; 6]);
        let mut law = DirectionalLaw::new(Dims::default_6dof());
        law.params_mut()
            .set_choice("cost", "occlusion")
            .expect("known choice");
        let mut dq = [0.0; 6];
        let rep = law
            .compute(&input(&e, j.as_ref(), &q, &lo, &hi, None), &mut dq)
            .expect("valid input");
        assert_all_close(
            &dq,
            &[-0.05, -0.1, 0.0, 0.0, 0.0, 0.0],
            1e-15,
            "only the main term remains",
        );
        assert_eq!(
            rep.secondary_cost, 0.0,
            "zero occlusion cost without occluder"
        );
    }

    #[test]
    fn malformed_occluder_is_refused() {
        let j_o = Mat::<f64>::zeros(2, 5);
        let j_points = Mat::<f64>::zeros(2, 6);
        let points = [0.0, 0.0];
        let view = OccluderView {
            x_o: [0.0, 0.0],
            j_o: j_o.as_ref(),
            points: &points,
            j_points: j_points.as_ref(),
        };
        let j = Mat::<f64>::identity(2, 6);
        let (e, q, lo, hi) = ([0.1, 0.2], [0.0; 6], [-3.0; 6], [3.0; 6]);
        let mut law = DirectionalLaw::new(Dims::default_6dof());
        let mut dq = [0.0; 6];
        let out = law.compute(&input(&e, j.as_ref(), &q, &lo, &hi, Some(view)), &mut dq);
        assert_eq!(
            out,
            Err(LawError::Dimensions),
            "a 2 × 5 occluder Jacobian for 6 joints is refused"
        );
        let out = law.compute(&input(&e, j.as_ref(), &q, &lo, &hi, None), &mut dq[..3]);
        assert_eq!(
            out,
            Err(LawError::Dimensions),
            "a command buffer shorter than n is refused"
        );
    }

    /// Random factors B (m × k) and C (k × 6) of a Jacobian of rank ≤ k.
    fn random_factors(m: usize, k: usize, seed: u64) -> (Mat<f64>, Mat<f64>) {
        let mut state = seed | 1;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let b = Mat::<f64>::from_fn(m, k, |_, _| next());
        let c = Mat::<f64>::from_fn(k, 6, |_, _| next());
        (b, c)
    }

    /// Random m × 6 Jacobian J = B C of rank ≤ k, from a seed.
    fn random_jacobian(m: usize, k: usize, seed: u64) -> Mat<f64> {
        let (b, c) = random_factors(m, k, seed);
        &b * &c
    }

    fn to_na(a: MatRef<'_, f64>) -> DMatrix<f64> {
        DMatrix::from_fn(a.nrows(), a.ncols(), |r, c| a[(r, c)])
    }

    /// Reference SVD triplets (σ_i, v_i, u_i) of J = B C above rcond = 1e-6,
    /// independent of faer and accurate for rank-deficient J: B = Q R, then
    /// the SVD of the small full-row-rank R C = U' Σ Vᵀ gives U = Q U'.
    fn reference_triplets(m: usize, k: usize, seed: u64) -> Vec<(f64, DVector<f64>, DVector<f64>)> {
        let (b, c) = random_factors(m, k, seed);
        let qr = to_na(b.as_ref()).qr();
        let small = qr.r() * to_na(c.as_ref());
        let svd = small.svd(true, true);
        let (u, v_t) = (svd.u.expect("U"), svd.v_t.expect("Vᵀ"));
        let s_max = svd.singular_values.max();
        let q = qr.q();
        (0..svd.singular_values.len())
            .filter(|&i| svd.singular_values[i] > 1e-6 * s_max)
            .map(|i| {
                let v = v_t.row(i).transpose();
                (svd.singular_values[i], v, &q * u.column(i))
            })
            .collect()
    }

    /// (m, rank bound): m in 1..6 full rank, and m ≥ 6 rank-deficient.
    fn shapes() -> impl Strategy<Value = (usize, usize)> {
        prop_oneof![(1usize..6).prop_map(|m| (m, m)), (6usize..12, 1usize..6)]
    }

    fn project_random(
        m: usize,
        k: usize,
        seed: u64,
        e: &[f64],
        z: &[f64],
        lambda: f64,
        horizon: f64,
    ) -> (
        Mat<f64>,
        DirectionalProjector,
        [f64; 6],
        [f64; 6],
        DirectionalStep,
    ) {
        let j = random_jacobian(m, k.min(m), seed);
        let mut proj = DirectionalProjector::new(12, 6);
        let (mut dq1, mut dq2) = ([0.0; 6], [0.0; 6]);
        let step = proj
            .project(
                j.as_ref(),
                &e[..m],
                lambda,
                horizon,
                1e-6,
                z,
                &mut dq1,
                &mut dq2,
            )
            .expect("valid");
        (j, proj, dq1, dq2, step)
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn directional_secondary_term_never_increases_a_task_component(
            (m, k) in shapes(),
            seed in any::<u64>(),
            e in prop::collection::vec(-1.0f64..1.0, 12),
            z in prop::collection::vec(-5.0f64..5.0, 6),
            lambda in 0.0f64..1.9,
            horizon in 0.01f64..0.5,
        ) {
            let (j, _, dq1, dq2, step) = project_random(m, k, seed, &e, &z, lambda, horizon);
            // Independent SVD: per-component condition (18) on a_i + T σ_i v_iᵀ dq2.
            let e_na = DVector::from_column_slice(&e[..m]);
            let dq2_na = DVector::from_column_slice(&dq2);
            let triplets = reference_triplets(m, k.min(m), seed);
            let rank = triplets.len();
            for (i, (sigma, v, u)) in triplets.iter().enumerate() {
                let a = (1.0 - lambda * horizon) * u.dot(&e_na);
                let y = horizon * sigma * v.dot(&dq2_na);
                prop_assert!((a + y).abs() <= a.abs() + 1e-9 * (1.0 + a.abs()),
                    "component {i}: |a + y| = {} > |a| = {}", (a + y).abs(), a.abs());
            }
            prop_assert_eq!(step.task_rank, rank, "rank agrees with the independent SVD");
            // Condition (9): ‖e + T J dq‖ ≤ ‖e + T J dq1‖.
            let jn = to_na(j.as_ref());
            let with = &e_na + jn.clone() * DVector::from_iterator(6, dq1.iter().zip(&dq2).map(|(a, b)| (a + b) * horizon));
            let without = &e_na + jn * DVector::from_iterator(6, dq1.iter().map(|a| a * horizon));
            prop_assert!(with.norm() <= without.norm() + 1e-9, "‖e(q + dq)‖ = {} > {}", with.norm(), without.norm());
        }

        #[test]
        fn directional_projector_with_zero_error_is_the_classical_one(
            (m, k) in shapes(),
            seed in any::<u64>(),
            z in prop::collection::vec(-5.0f64..5.0, 6),
        ) {
            let (_, proj, _, dq2, step) = project_random(m, k, seed, &[0.0; 12], &z, 0.5, 0.5);
            // I − J⁺J = I − Σ v_i v_iᵀ over the row space of J.
            let mut classic = DMatrix::<f64>::identity(6, 6);
            for (_, v, _) in reference_triplets(m, k.min(m), seed) {
                classic -= &v * v.transpose();
            }
            let p = proj.projector();
            for r in 0..6 {
                for c in 0..6 {
                    prop_assert!((p[(r, c)] - classic[(r, c)]).abs() < 1e-9,
                        "P_z[{r},{c}] = {} vs (I − J⁺J) = {}", p[(r, c)], classic[(r, c)]);
                }
            }
            let classic_z = &classic * DVector::from_column_slice(&z);
            for r in 0..6 {
                prop_assert!((dq2[r] - classic_z[r]).abs() < 1e-9, "P_z z = (I − J⁺J) z");
            }
            prop_assert_eq!(step.free_directions, 6 - step.task_rank, "n − rank free directions");
        }

        #[test]
        fn directional_projector_is_not_zero_for_a_full_rank_task_with_error(
            m in 1usize..6,
            seed in any::<u64>(),
            e in prop::collection::vec(0.1f64..1.0, 12),
            z in prop::collection::vec(-5.0f64..5.0, 6),
        ) {
            let (_, proj, _, dq2, step) = project_random(m, m, seed, &e, &z, 0.5, 0.5);
            let p = proj.projector();
            let frobenius: f64 = (0..6).flat_map(|r| (0..6).map(move |c| (r, c))).map(|(r, c)| p[(r, c)].powi(2)).sum::<f64>().sqrt();
            prop_assert!(frobenius >= ((6 - m) as f64).sqrt() - 1e-9, "‖P_z‖_F = {frobenius}");
            prop_assert!(step.free_directions >= 6 - m, "at least the null directions are free");
            prop_assert!(dq2.iter().all(|x| x.is_finite()), "finite secondary term");
        }

        #[test]
        fn directional_frees_directions_of_a_fully_constraining_task(
            seed in any::<u64>(),
            e in prop::collection::vec(-1.0f64..1.0, 6),
        ) {
            // Square full-rank task (Mansard §V-A): the classical projector is
            // zero; a z along J⁺(−e) decreases every component, so P_z ≠ 0.
            let j = random_jacobian(6, 6, seed);
            let jn = to_na(j.as_ref());
            prop_assume!(jn.singular_values().min() > 1e-3);
            prop_assume!(e.iter().any(|x| x.abs() > 1e-3));
            let minus_e = DVector::from_iterator(6, e.iter().map(|x| -0.1 * x));
            let z_na = jn.clone().try_inverse().expect("invertible") * minus_e;
            let z: Vec<f64> = z_na.iter().copied().collect();
            let mut proj = DirectionalProjector::new(6, 6);
            let (mut dq1, mut dq2) = ([0.0; 6], [0.0; 6]);
            let step = proj.project(j.as_ref(), &e, 0.5, 0.5, 1e-6, &z, &mut dq1, &mut dq2).expect("valid");
            prop_assert_eq!(step.task_rank, 6, "full rank");
            prop_assert_eq!(step.free_directions, 6, "every direction is free: p = {:?}", proj.coefficients());
            prop_assert!(dq2.iter().zip(&z).all(|(a, b)| (a - b).abs() < 1e-12), "z passes unchanged");
            prop_assert!(step.free_directions > 0, "the projector is not zero");
        }
    }
}
