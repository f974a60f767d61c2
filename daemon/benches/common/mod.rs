//! Realistic synthetic control inputs for the benchmarks: an IBVS task of
//! m/2 image points on a planar target seen by the Viper s850's eye-in-hand
//! camera, built the way `servo::task::TaskBuilder` builds them
//! (J = L_s cVe eJe, Chaumette & Hutchinson 2006 eq. 11), with the joint and
//! eye-in-hand visibility constraints and an occluder. `TaskBuilder` itself
//! is capped at 16 points (32 rows), so the 96-row task is built here.

#![allow(dead_code)]

use faer::Mat;
use kinematics::nalgebra::Point3;
use kinematics::{interaction, twist, Camera, Robot, Viper850, MAX_DOF};
use servo::{ConstraintKind, Constraints, Dims, OccluderView, RobotState, Task, TickInput};

/// Main-task sizes (rows of J) every benchmark runs at.
pub const SIZES: [usize; 4] = [8, 14, 24, 96];

/// Sizes the laws are built for in the benchmarks: up to 96 task rows and
/// 6 joints + 2 × 48 image constraints.
pub const DIMS: Dims = Dims {
    max_task: 96,
    max_constraints: MAX_DOF + 96,
    dof: MAX_DOF,
};

/// Owned buffers behind one `TickInput`.
pub struct Scene {
    pub m: usize,
    /// Joints of the robot.
    pub n: usize,
    e: Vec<f64>,
    pub j: Mat<f64>,
    j_desired: Mat<f64>,
    q: [f64; MAX_DOF],
    q_min: [f64; MAX_DOF],
    q_max: [f64; MAX_DOF],
    e_j_e: Mat<f64>,
    c_s: Vec<f64>,
    c_lower: Vec<f64>,
    c_upper: Vec<f64>,
    c_kind: Vec<ConstraintKind>,
    c_j: Mat<f64>,
    x_o: [f64; 2],
    j_o: Mat<f64>,
    points: Vec<f64>,
}

/// Row-block copy of the first `dst.ncols()` columns of a 2 × `MAX_DOF`
/// nalgebra product into a faer matrix.
fn put_rows(dst: &mut Mat<f64>, row: usize, l: &kinematics::nalgebra::SMatrix<f64, 2, MAX_DOF>) {
    for r in 0..2 {
        for c in 0..dst.ncols() {
            dst[(row + r, c)] = l[(r, c)];
        }
    }
}

impl Scene {
    /// The task of `m / 2` points (m even) seen from a camera displaced from
    /// the desired pose by a few centimetres and about 12°.
    pub fn new(m: usize) -> Self {
        let q = [0.1, -0.6, 0.5, 0.2, 0.7, -0.3, 0.0];
        Self::on(m, &Viper850::default(), q, &Viper850::e_m_c_default())
    }

    /// The same task on the 7-joint Panda, near its ready pose, the
    /// camera 5 cm along its flange axis.
    pub fn panda(m: usize) -> Self {
        let mut q = kinematics::panda_dh::Q_READY;
        q[0] += 0.1;
        q[2] -= 0.2;
        Self::on(
            m,
            &kinematics::PandaDh::default(),
            q,
            &kinematics::PandaDh::e_m_c_default(),
        )
    }

    fn on(
        m: usize,
        robot: &dyn Robot,
        q: [f64; MAX_DOF],
        e_m_c: &kinematics::nalgebra::Isometry3<f64>,
    ) -> Self {
        assert!(m.is_multiple_of(2) && m >= 2, "m = 2 × points");
        let k = m / 2;
        let cam = Camera::viper_default();
        let e_j_e = robot.e_j_e(&q);
        let c_j_e = twist::velocity_twist(&e_m_c.inverse()) * e_j_e;
        let cd_m_o = twist::pose([0.0, 0.0, 0.5], [0.0, 0.0, 0.0]);
        let c_m_o = twist::pose([0.03, -0.02, 0.58], [0.1, -0.05, 0.18]);
        // Points on a square grid of the target plane, ±10 cm.
        let cols = (k as f64).sqrt().ceil() as usize;
        let rows = k.div_ceil(cols);
        let step = |i: usize, n: usize| {
            if n <= 1 {
                0.0
            } else {
                -0.1 + 0.2 * i as f64 / (n - 1) as f64
            }
        };
        let mut e = vec![0.0; m];
        let n = robot.dof();
        let mut j = Mat::zeros(m, n);
        let mut j_desired = Mat::zeros(m, n);
        let p = n + m;
        let mut c_s = vec![0.0; p];
        let mut c_lower = vec![0.0; p];
        let mut c_upper = vec![0.0; p];
        let mut c_kind = vec![ConstraintKind::Joint; p];
        let mut c_j = Mat::zeros(p, n);
        let (q_min, q_max) = (robot.q_min(), robot.q_max());
        for i in 0..n {
            c_s[i] = q[i];
            c_lower[i] = q_min[i];
            c_upper[i] = q_max[i];
            c_j[(i, i)] = 1.0;
        }
        let mut points = vec![0.0; m];
        for i in 0..k {
            // A slight wobble so that no two rows are exactly collinear.
            let o_p = Point3::new(
                step(i % cols, cols) + 0.003 * (i as f64).sin(),
                step(i / cols, rows) + 0.002 * (i as f64).cos(),
                0.0,
            );
            let c = cam.project_from(&c_m_o, &o_p);
            let d = cam.project_from(&cd_m_o, &o_p);
            e[2 * i] = c.x - d.x;
            e[2 * i + 1] = c.y - d.y;
            points[2 * i] = c.x;
            points[2 * i + 1] = c.y;
            put_rows(
                &mut j,
                2 * i,
                &(interaction::point_xy(c.x, c.y, c.z) * c_j_e),
            );
            put_rows(
                &mut j_desired,
                2 * i,
                &(interaction::point_xy(d.x, d.y, d.z) * c_j_e),
            );
            let row = n + 2 * i;
            let l_uv = interaction::point_uv(cam.px, cam.py, c.x, c.y, c.z) * c_j_e;
            put_rows(&mut c_j, row, &l_uv);
            c_s[row] = c.u;
            c_s[row + 1] = c.v;
            c_upper[row] = cam.width;
            c_upper[row + 1] = cam.height;
            c_kind[row] = ConstraintKind::ImageEyeInHand;
            c_kind[row + 1] = ConstraintKind::ImageEyeInHand;
        }
        let x_o = [0.02, 0.01];
        let mut j_o = Mat::zeros(2, n);
        put_rows(
            &mut j_o,
            0,
            &(interaction::point_xy(x_o[0], x_o[1], 0.3) * c_j_e),
        );
        let mut e_j_e_m = Mat::zeros(6, n);
        for r in 0..6 {
            for c in 0..n {
                e_j_e_m[(r, c)] = e_j_e[(r, c)];
            }
        }
        Self {
            m,
            n,
            e,
            j,
            j_desired,
            q,
            q_min,
            q_max,
            e_j_e: e_j_e_m,
            c_s,
            c_lower,
            c_upper,
            c_kind,
            c_j,
            x_o,
            j_o,
            points,
        }
    }

    /// The law's view of the scene.
    pub fn input(&self) -> TickInput<'_> {
        TickInput {
            time_s: 0.5,
            dt_s: 1e-3,
            task: Task {
                e: &self.e,
                j: self.j.as_ref(),
                j_desired: self.j_desired.as_ref(),
                px_per_unit: 868.5,
            },
            robot: RobotState {
                q: &self.q[..self.n],
                q_min: &self.q_min[..self.n],
                q_max: &self.q_max[..self.n],
                e_j_e: self.e_j_e.as_ref(),
            },
            constraints: Constraints {
                s: &self.c_s,
                lower: &self.c_lower,
                upper: &self.c_upper,
                kind: &self.c_kind,
                j: self.c_j.as_ref(),
            },
            occluder: Some(OccluderView {
                x_o: self.x_o,
                j_o: self.j_o.as_ref(),
                points: &self.points,
                j_points: self.j.as_ref(),
            }),
        }
    }
}

/// faer's plain low-level SVD and pseudo-inverse, allocation-free after
/// `new` (the engine `servo::linalg` started from), as reference.
pub struct FaerPinv {
    u: Mat<f64>,
    v: Mat<f64>,
    s: Mat<f64>,
    pub pinv: Mat<f64>,
    mem: faer::dyn_stack::MemBuffer,
}

impl FaerPinv {
    pub fn new(m: usize, n: usize) -> Self {
        use faer::linalg::svd::{self, ComputeSvdVectors};
        let k = m.min(n);
        let req = faer::dyn_stack::StackReq::any_of(&[
            svd::svd_scratch::<f64>(
                m,
                n,
                ComputeSvdVectors::Thin,
                ComputeSvdVectors::Thin,
                faer::Par::Seq,
                Default::default(),
            ),
            svd::pseudoinverse_from_svd_scratch::<f64>(m, n, faer::Par::Seq),
        ]);
        Self {
            u: Mat::zeros(m, k),
            v: Mat::zeros(n, k),
            s: Mat::zeros(k, 1),
            pinv: Mat::zeros(n, m),
            mem: faer::dyn_stack::MemBuffer::new(req),
        }
    }

    /// SVD of `a` then A⁺ with singular values below 1e-6 σ_max dropped.
    pub fn run(&mut self, a: faer::MatRef<'_, f64>) -> bool {
        use faer::linalg::svd;
        let stack = faer::dyn_stack::MemStack::new(&mut self.mem);
        let ok = svd::svd(
            a,
            self.s.as_mut().col_mut(0).as_diagonal_mut(),
            Some(self.u.as_mut()),
            Some(self.v.as_mut()),
            faer::Par::Seq,
            stack,
            Default::default(),
        )
        .is_ok();
        svd::pseudoinverse_from_svd_with_tolerance(
            self.pinv.as_mut(),
            self.s.as_ref().col(0).as_diagonal(),
            self.u.as_ref(),
            self.v.as_ref(),
            0.0,
            1e-6,
            faer::Par::Seq,
            stack,
        );
        ok
    }
}

/// nalgebra: SVD then A⁺ with the same relative threshold (allocates for DMatrix).
pub fn nalgebra_pinv_dyn(
    a: &kinematics::nalgebra::DMatrix<f64>,
) -> kinematics::nalgebra::DMatrix<f64> {
    let svd = a.clone().svd(true, true);
    let tol = 1e-6 * svd.singular_values.max();
    svd.pseudo_inverse(tol).unwrap_or_else(|_| a.transpose())
}

/// The same on fixed-size matrices (stack only).
pub fn nalgebra_pinv_static<const M: usize>(
    a: &kinematics::nalgebra::SMatrix<f64, M, 6>,
) -> kinematics::nalgebra::SMatrix<f64, 6, M>
where
    kinematics::nalgebra::Const<M>: kinematics::nalgebra::DimMin<
        kinematics::nalgebra::Const<6>,
        Output = kinematics::nalgebra::Const<6>,
    >,
{
    let svd = a.svd(true, true);
    let tol = 1e-6 * svd.singular_values.max();
    svd.pseudo_inverse(tol).unwrap_or_else(|_| a.transpose())
}

/// nalgebra copies of a faer matrix.
pub fn to_dmatrix(a: faer::MatRef<'_, f64>) -> kinematics::nalgebra::DMatrix<f64> {
    kinematics::nalgebra::DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)])
}

pub fn to_smatrix<const M: usize>(
    a: faer::MatRef<'_, f64>,
) -> kinematics::nalgebra::SMatrix<f64, M, 6> {
    kinematics::nalgebra::SMatrix::from_fn(|i, j| a[(i, j)])
}

/// The schemes the benchmarks time (hold computes nothing).
pub const SCHEMES: [&str; 5] = ["classic", "gpm", "directional", "fusion", "weighted"];
