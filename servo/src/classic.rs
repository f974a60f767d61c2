//! `classic`: the baseline image-based (or position-based) visual servo,
//! q̇ = −λ J⁺ e with J = L_s cVe eJe (Chaumette & Hutchinson 2006, eq. 4–5
//! lifted to joint space; ViSP's `vpServo::EYEINHAND_L_cVe_eJe`).
//!
//! | symbol | meaning |
//! |---|---|
//! | e = s − s* | task error (`Task::e`) |
//! | J | task Jacobian in joint space, L_s chosen by `interaction` |
//! | λ | gain (1/s) |
//! | rcond | relative singular-value threshold of the pseudo-inverse |

use super::linalg::Svd;
use super::{
    check_input, ControlLaw, Dims, LawError, ParamSpec, ParamTable, TickInput, TickReport,
};
use faer::{Mat, MatRef};

pub const NAME: &str = "classic";

/// Where the interaction matrix is evaluated (ViSP's vpServo::vpServoIteractionMatrixType).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InteractionSource {
    /// L_s at the current features (and current depths).
    Current,
    /// L_s* at the desired features (constant near convergence).
    Desired,
    /// ½ (L_s + L_s*), the well-behaved compromise.
    Mean,
}

impl InteractionSource {
    pub const CHOICES: &'static [&'static str] = &["current", "desired", "mean"];

    pub fn from_index(i: usize) -> Self {
        match i {
            1 => Self::Desired,
            2 => Self::Mean,
            _ => Self::Current,
        }
    }
}

/// Picks or blends the task Jacobian according to `source`, into `buf` when
/// a blend is needed. Shared by every law that offers the choice.
pub fn select_jacobian<'a>(
    source: InteractionSource,
    j: MatRef<'a, f64>,
    j_desired: MatRef<'a, f64>,
    buf: &'a mut Mat<f64>,
) -> MatRef<'a, f64> {
    match source {
        InteractionSource::Current => j,
        InteractionSource::Desired => j_desired,
        InteractionSource::Mean => {
            let (m, n) = j.shape();
            let mut out = buf.as_mut().submatrix_mut(0, 0, m, n);
            for c in 0..n {
                for r in 0..m {
                    out[(r, c)] = 0.5 * (j[(r, c)] + j_desired[(r, c)]);
                }
            }
            buf.as_ref().submatrix(0, 0, m, n)
        }
    }
}

const LAMBDA: usize = 0;
const INTERACTION: usize = 1;
const RCOND: usize = 2;

const SPECS: &[ParamSpec] = &[
    ParamSpec::real("lambda", "1/s", "gain λ of q̇ = −λ J⁺ e", 0.5, 0.0, 20.0),
    ParamSpec::choice(
        "interaction",
        "interaction matrix at the current features, the desired ones, or their mean",
        0,
        InteractionSource::CHOICES,
    ),
    ParamSpec::real(
        "rcond",
        "",
        "singular values below rcond·σ_max are treated as zero in J⁺",
        1e-6,
        1e-12,
        0.1,
    ),
];

/// The classic law with its preallocated workspace.
pub struct ClassicLaw {
    params: ParamTable,
    dims: Dims,
    svd: Svd,
    j_buf: Mat<f64>,
    de: Vec<f64>,
}

impl ClassicLaw {
    pub fn new(dims: Dims) -> Self {
        Self {
            params: ParamTable::new(SPECS),
            dims,
            svd: Svd::new(dims.max_task, dims.dof),
            j_buf: Mat::zeros(dims.max_task.max(1), dims.dof.max(1)),
            de: vec![0.0; dims.max_task.max(1)],
        }
    }

    /// Allocates faer's per-thread buffers now (call on the loop's thread).
    pub fn warm_up(&mut self) {
        self.svd.warm_up();
    }
}

impl ControlLaw for ClassicLaw {
    name_and_params!();

    fn compute(&mut self, input: &TickInput, dq: &mut [f64]) -> Result<TickReport, LawError> {
        check_input(input, &self.dims)?;
        let lambda = self.params.get(LAMBDA);
        let source = InteractionSource::from_index(self.params.choice(INTERACTION));
        let t = &input.task;
        let n = input.robot.q.len();
        let j = select_jacobian(source, t.j, t.j_desired, &mut self.j_buf);
        self.svd.decompose(j).map_err(|_| LawError::Svd)?;
        let m = t.e.len();
        let error_norm = scale_and_norm(-lambda, t.e, &mut self.de[..m]);
        // q̇ = J⁺ (−λ e), without forming J⁺ (`Svd::solve`).
        let rank = self
            .svd
            .solve(self.params.get(RCOND), &self.de[..m], &mut dq[..n]);
        dq[n..].fill(0.0);
        Ok(TickReport {
            error_norm,
            lambda,
            task_rank: rank as u32,
            projector_rank: (n - rank.min(n)) as u32,
            ..TickReport::empty()
        })
    }

    fn reset(&mut self) {}
}

/// out = α e and ‖e‖₂ in one pass (four partial sums: vectorizes).
fn scale_and_norm(alpha: f64, e: &[f64], out: &mut [f64]) -> f64 {
    let mut acc = [0.0; 4];
    let len = e.len().min(out.len());
    let (e, out) = (&e[..len], &mut out[..len]);
    let body = len - len % 4;
    for (x, y) in e[..body]
        .chunks_exact(4)
        .zip(out[..body].chunks_exact_mut(4))
    {
        for k in 0..4 {
            acc[k] += x[k] * x[k];
            y[k] = alpha * x[k];
        }
    }
    for (x, y) in e[body..].iter().zip(&mut out[body..]) {
        acc[0] += x * x;
        *y = alpha * x;
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])).sqrt()
}

#[cfg(test)]
mod tests {
    use super::super::{ConstraintKind, Constraints, RobotState, Task};
    use super::*;

    /// Builds an input around a task (e, J) for a 6-joint robot at q = 0.
    pub fn input<'a>(e: &'a [f64], j: MatRef<'a, f64>, q: &'a [f64; 6]) -> TickInput<'a> {
        const LIMIT: [f64; 6] = [3.0; 6];
        const NEG: [f64; 6] = [-3.0; 6];
        static KINDS: [ConstraintKind; 0] = [];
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
                q_min: &NEG,
                q_max: &LIMIT,
                e_j_e: j,
            },
            constraints: Constraints {
                s: &[],
                lower: &[],
                upper: &[],
                kind: &KINDS,
                j: MatRef::from_row_major_slice(&[], 0, 6),
            },
            occluder: None,
        }
    }

    #[test]
    fn classic_one_step_by_hand_equals_minus_lambda_j_inverse_e() {
        // J = diag(2, 4, 1, 1, 1, 1) (square, invertible): q̇ = −λ J⁻¹ e.
        let j = Mat::<f64>::from_fn(6, 6, |r, c| {
            if r != c {
                0.0
            } else {
                [2.0, 4.0, 1.0, 1.0, 1.0, 1.0][r]
            }
        });
        let e = [1.0, 1.0, 0.0, 0.0, 0.0, -2.0];
        let q = [0.0; 6];
        let mut law = ClassicLaw::new(Dims::default_6dof());
        let mut dq = [0.0; 6];
        let rep = law
            .compute(&input(&e, j.as_ref(), &q), &mut dq)
            .expect("valid input");
        let expected = [-0.25, -0.125, 0.0, 0.0, 0.0, 1.0];
        for (a, b) in dq.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "q̇ = {dq:?}, expected {expected:?}");
        }
        assert_eq!(rep.task_rank, 6, "full-rank 6×6 task");
        assert!((rep.error_norm - 6f64.sqrt()).abs() < 1e-12, "‖e‖ = √6");
    }

    #[test]
    fn classic_refuses_non_finite_task_error() {
        let j = Mat::<f64>::identity(6, 6);
        let e = [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0];
        let q = [0.0; 6];
        let mut law = ClassicLaw::new(Dims::default_6dof());
        let mut dq = [9.0; 6];
        let out = law.compute(&input(&e, j.as_ref(), &q), &mut dq);
        assert_eq!(out, Err(LawError::NonFinite), "NaN in e must be refused");
    }

    #[test]
    fn mean_interaction_is_the_average_of_both_jacobians() {
        let j = Mat::<f64>::from_fn(2, 2, |r, c| (r * 2 + c) as f64);
        let jd = Mat::<f64>::from_fn(2, 2, |r, c| 10.0 + (r * 2 + c) as f64);
        let mut buf = Mat::zeros(4, 4);
        let m = select_jacobian(InteractionSource::Mean, j.as_ref(), jd.as_ref(), &mut buf);
        assert_eq!(m[(1, 1)], 8.0, "½(3 + 13) = 8");
    }
}
