//! Test fixture of the weighted laws (`fusion`, `weighted`): an owned tick
//! input that a test builds, alters field by field and lends as a
//! [`TickInput`], and the helpers their tests share.

use faer::Mat;

use super::weights::ESCAPE_PERIOD_S;
use super::{ConstraintKind, Constraints, Dims, RobotState, Task, TickInput};

/// Control period of every [`OwnedInput`], s.
pub(crate) const DT_S: f64 = 1e-3;

/// Sizes the two-joint test laws are built with.
pub(crate) const DIMS: Dims = Dims {
    max_task: 8,
    max_constraints: 8,
    dof: 2,
};

/// Everything a [`TickInput`] borrows, owned.
pub(crate) struct OwnedInput {
    pub e: Vec<f64>,
    pub j: Mat<f64>,
    pub j_desired: Mat<f64>,
    pub q: Vec<f64>,
    pub q_min: Vec<f64>,
    pub q_max: Vec<f64>,
    pub e_j_e: Mat<f64>,
    pub s: Vec<f64>,
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
    pub kind: Vec<ConstraintKind>,
    pub j_c: Mat<f64>,
}

impl OwnedInput {
    /// Main task e with J = J* = I (m × n), the robot at q with every joint
    /// on [q_min, q_max], eJe = I (n × n), no constraint rows.
    pub(crate) fn identity(e: &[f64], q: &[f64], q_min: f64, q_max: f64) -> Self {
        let (m, n) = (e.len(), q.len());
        Self {
            e: e.to_vec(),
            j: Mat::identity(m, n),
            j_desired: Mat::identity(m, n),
            q: q.to_vec(),
            q_min: vec![q_min; n],
            q_max: vec![q_max; n],
            e_j_e: Mat::identity(n, n),
            s: Vec::new(),
            lower: Vec::new(),
            upper: Vec::new(),
            kind: Vec::new(),
            j_c: Mat::zeros(0, n),
        }
    }

    /// Makes the joint positions the constraint rows: s = q on
    /// [q_min, q_max], J_c = I (copies: altering a robot field later leaves
    /// the rows as they were).
    pub(crate) fn with_joint_constraints(mut self) -> Self {
        let n = self.q.len();
        self.s = self.q.clone();
        self.lower = self.q_min.clone();
        self.upper = self.q_max.clone();
        self.kind = vec![ConstraintKind::Joint; n];
        self.j_c = Mat::identity(n, n);
        self
    }

    /// Adds one constraint row: feature s of `kind` on [lower, upper], with
    /// Jacobian row `j_row` (n).
    pub(crate) fn with_constraint(
        mut self,
        kind: ConstraintKind,
        s: f64,
        [lower, upper]: [f64; 2],
        j_row: &[f64],
    ) -> Self {
        let p = self.s.len();
        let old = &self.j_c;
        self.j_c = Mat::from_fn(p + 1, j_row.len(), |i, k| {
            if i < p {
                old[(i, k)]
            } else {
                j_row[k]
            }
        });
        self.s.push(s);
        self.lower.push(lower);
        self.upper.push(upper);
        self.kind.push(kind);
        self
    }

    /// The tick input at t = 0, dt = [`DT_S`], without occluder.
    pub(crate) fn input(&self) -> TickInput<'_> {
        TickInput {
            time_s: 0.0,
            dt_s: DT_S,
            task: Task {
                e: &self.e,
                j: self.j.as_ref(),
                j_desired: self.j_desired.as_ref(),
                px_per_unit: f64::NAN,
            },
            robot: RobotState {
                q: &self.q,
                q_min: &self.q_min,
                q_max: &self.q_max,
                e_j_e: self.e_j_e.as_ref(),
            },
            constraints: Constraints {
                s: &self.s,
                lower: &self.lower,
                upper: &self.upper,
                kind: &self.kind,
                j: self.j_c.as_ref(),
            },
            occluder: None,
        }
    }
}

/// |a − b| ≤ tol.
pub(crate) fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

/// α⁺ and α⁻ over one tick of dt = [`DT_S`] = 1 ms (they are given per
/// T = [`ESCAPE_PERIOD_S`] = 10 ms).
pub(crate) fn per_tick(factor: f64) -> f64 {
    factor.powf(DT_S / ESCAPE_PERIOD_S)
}
