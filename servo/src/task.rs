//! The task builder: turns the joints and what the cameras see
//! (`observation`) into the inputs of a control law (`TickInput`), in
//! preallocated buffers.
//!
//! - IBVS: s = normalized image points (x, y), J = L_s cVe eJe, L_s* at the
//!   desired features projected from the desired pose c*Mo (so `target`
//!   requests are poses, as in ViSP's examples).
//! - PBVS: s = (c*t_c, θu), s* = 0, J = L cVe eJe (Chaumette & Hutchinson 2006, eq. 23).
//! - Constraints (for the fusion/weighted schemes): joints first, then u, v of
//!   every eye-in-hand point, then u, v of every eye-to-hand marker.

use crate::observation::{Joints, Observation, TaskError, MAX_MARKERS, MAX_POINTS};
use crate::prediction::{predict_first_order, FeaturePrediction};
use crate::{ConstraintKind, Constraints, OccluderView, RobotState, Task, TickInput};
use faer::Mat;
use kinematics::nalgebra::{Isometry3, Matrix3, Point3, SMatrix, Vector3};
use kinematics::{interaction, twist, Camera, Jacobian, Robot, Viper850, MAX_DOF};

/// The main task's features.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// Image points (2 features per point).
    Ibvs,
    /// Pose: translation + θu (6 features).
    Pbvs,
}

impl TaskKind {
    pub const NAMES: &'static [&'static str] = &["ibvs", "pbvs"];

    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "ibvs" => Some(Self::Ibvs),
            "pbvs" => Some(Self::Pbvs),
            _ => None,
        }
    }
}

/// Sizes of the builder's buffers.
pub const MAX_TASK: usize = 2 * MAX_POINTS;
pub const MAX_CONSTRAINTS: usize = MAX_DOF + 2 * MAX_POINTS + 2 * MAX_MARKERS;
/// The sizes of any task this builder makes: a law built for them takes
/// every task, at every supported joint count.
pub const TASK_DIMS: crate::Dims = crate::Dims {
    max_task: MAX_TASK,
    max_constraints: MAX_CONSTRAINTS,
    dof: MAX_DOF,
};

/// What the builder needs besides the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskConfig {
    pub kind: TaskKind,
    /// End-effector → camera transform eMc.
    pub e_m_c: Isometry3<f64>,
    /// Desired pose of the target in the camera frame c*Mo.
    pub cd_m_o: Isometry3<f64>,
    /// Minimum visible points for an IBVS task (all by default: 0 = all).
    pub min_visible_points: usize,
    /// Add eye-in-hand visibility constraints (u, v of every point).
    pub visibility_constraints: bool,
    /// Add eye-to-hand marker visibility constraints.
    pub eye_to_hand_constraints: bool,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            kind: TaskKind::Ibvs,
            e_m_c: Viper850::e_m_c_default(),
            cd_m_o: twist::pose([0.0, 0.0, 0.5], [0.0, 0.0, 0.0]),
            min_visible_points: 0,
            visibility_constraints: true,
            eye_to_hand_constraints: true,
        }
    }
}

/// Builds `TickInput`s without allocating.
pub struct TaskBuilder {
    pub config: TaskConfig,
    n: usize,
    m: usize,
    p: usize,
    q: [f64; MAX_DOF],
    q_min: [f64; MAX_DOF],
    q_max: [f64; MAX_DOF],
    /// Maximum joint speeds of the robot model of the last build.
    dq_max: [f64; MAX_DOF],
    e: [f64; MAX_TASK],
    j: Mat<f64>,
    j_desired: Mat<f64>,
    e_j_e: Mat<f64>,
    c_s: [f64; MAX_CONSTRAINTS],
    c_lower: [f64; MAX_CONSTRAINTS],
    c_upper: [f64; MAX_CONSTRAINTS],
    c_kind: [ConstraintKind; MAX_CONSTRAINTS],
    c_j: Mat<f64>,
    occluder: Option<[f64; 2]>,
    j_o: Mat<f64>,
    j_points: Mat<f64>,
    points_xy: [f64; MAX_TASK],
    px_per_unit: f64,
    /// Focal lengths (px) of the eye-in-hand camera of the last build.
    focal_px: [f64; 2],
    /// Current and desired image points in pixels, for telemetry.
    pub points_px: [[f64; 2]; MAX_POINTS],
    pub desired_px: [[f64; 2]; MAX_POINTS],
    pub n_points: usize,
    /// RMS pixel error of the image points (NaN for PBVS).
    pub error_px: f64,
}

impl TaskBuilder {
    pub fn new(config: TaskConfig) -> Self {
        Self {
            config,
            n: 0,
            m: 0,
            p: 0,
            q: [0.0; MAX_DOF],
            q_min: [0.0; MAX_DOF],
            q_max: [0.0; MAX_DOF],
            dq_max: [0.0; MAX_DOF],
            e: [0.0; MAX_TASK],
            j: Mat::zeros(MAX_TASK, MAX_DOF),
            j_desired: Mat::zeros(MAX_TASK, MAX_DOF),
            e_j_e: Mat::zeros(6, MAX_DOF),
            c_s: [0.0; MAX_CONSTRAINTS],
            c_lower: [0.0; MAX_CONSTRAINTS],
            c_upper: [0.0; MAX_CONSTRAINTS],
            c_kind: [ConstraintKind::Joint; MAX_CONSTRAINTS],
            c_j: Mat::zeros(MAX_CONSTRAINTS, MAX_DOF),
            occluder: None,
            j_o: Mat::zeros(2, MAX_DOF),
            j_points: Mat::zeros(MAX_TASK, MAX_DOF),
            points_xy: [0.0; MAX_TASK],
            px_per_unit: f64::NAN,
            focal_px: [f64::NAN; 2],
            points_px: [[0.0; 2]; MAX_POINTS],
            desired_px: [[0.0; 2]; MAX_POINTS],
            n_points: 0,
            error_px: f64::NAN,
        }
    }

    /// Number of joints and main-task rows of the last build.
    pub fn dof(&self) -> usize {
        self.n
    }

    pub fn task_rows(&self) -> usize {
        self.m
    }

    pub fn q(&self) -> &[f64] {
        &self.q[..self.n]
    }

    pub fn q_limits(&self) -> (&[f64], &[f64]) {
        (&self.q_min[..self.n], &self.q_max[..self.n])
    }

    /// Maximum joint speeds (rad/s or m/s) of the robot model of the last
    /// build: the daemon never commands more (the plant saturates at the
    /// same values).
    pub fn dq_max(&self) -> &[f64] {
        &self.dq_max[..self.n]
    }

    /// Fills every buffer from the joints and the observation of `robot`.
    /// Finite values are the caller's check (the laws refuse non-finite
    /// inputs); an `Err` means the samples make no task (then nothing may be
    /// computed).
    pub fn build(
        &mut self,
        robot: &dyn Robot,
        joint: &Joints,
        sensor: &Observation,
    ) -> Result<(), TaskError> {
        check_shapes(joint, sensor)?;
        self.n = joint.q.len();
        self.q = [0.0; MAX_DOF];
        self.q[..self.n].copy_from_slice(joint.q);
        self.q_min[..self.n].copy_from_slice(joint.q_min);
        self.q_max[..self.n].copy_from_slice(joint.q_max);
        if robot.dof() != self.n {
            return Err(TaskError::ModelMismatch);
        }
        self.dq_max = [0.0; MAX_DOF];
        self.dq_max[..self.n].copy_from_slice(&robot.dq_max()[..self.n]);
        let e_j_e = robot.e_j_e(&self.q);
        let f_j_e = robot.f_j_e(&self.q);
        let f_m_e = robot.f_m_e(&self.q);
        let c_m_e = self.config.e_m_c.inverse();
        // cJe = cVe eJe: the camera twist produced by q̇.
        let c_j_e = twist::velocity_twist(&c_m_e) * e_j_e;
        copy_block(&e_j_e, 6, self.n, &mut self.e_j_e, 0);
        match self.config.kind {
            TaskKind::Ibvs => self.build_ibvs(sensor, &c_j_e)?,
            TaskKind::Pbvs => self.build_pbvs(sensor, &c_j_e)?,
        }
        self.fill_image_px(sensor);
        self.build_constraints(sensor, &c_j_e, &f_m_e, &f_j_e);
        self.build_occluder(sensor, &c_j_e);
        Ok(())
    }

    fn build_ibvs(&mut self, sensor: &Observation, c_j_e: &Jacobian) -> Result<(), TaskError> {
        let points = sensor.points;
        let needed = match self.config.min_visible_points {
            0 => points.len(),
            k => k.min(points.len()),
        };
        if points.is_empty() || sensor.visible_points() < needed {
            return Err(TaskError::NotEnoughPoints);
        }
        let cam = sensor.camera;
        self.m = 2 * points.len();
        for (i, p) in points.iter().enumerate() {
            let o_p = sensor.o_p_points_m[i];
            let d = cam.project_from(&self.config.cd_m_o, &Point3::new(o_p[0], o_p[1], o_p[2]));
            // NaN compares false: a NaN depth is refused too.
            if d.z.is_nan() || d.z <= 0.0 {
                return Err(TaskError::DesiredPoseInvalid);
            }
            if p.z_m.is_nan() || p.z_m <= 0.0 {
                return Err(TaskError::NotEnoughPoints);
            }
            self.e[2 * i] = p.x - d.x;
            self.e[2 * i + 1] = p.y - d.y;
            let l = interaction::point_xy(p.x, p.y, p.z_m) * c_j_e;
            let l_d = interaction::point_xy(d.x, d.y, d.z) * c_j_e;
            copy_block(&l, 2, self.n, &mut self.j, 2 * i);
            copy_block(&l_d, 2, self.n, &mut self.j_desired, 2 * i);
            self.desired_px[i] = [d.u, d.v];
        }
        self.px_per_unit = 0.5 * (cam.px + cam.py);
        self.focal_px = [cam.px, cam.py];
        Ok(())
    }

    fn build_pbvs(&mut self, sensor: &Observation, c_j_e: &Jacobian) -> Result<(), TaskError> {
        let c_m_o = twist::pose(sensor.c_t_o_m, sensor.c_thetau_o_rad);
        let (t, tu) = interaction::pbvs_feature(&c_m_o, &self.config.cd_m_o);
        let cd_m_c = self.config.cd_m_o * c_m_o.inverse();
        let cd_r_c: Matrix3<f64> = cd_m_c.rotation.to_rotation_matrix().into_inner();
        let l = interaction::pbvs(&cd_r_c, &tu) * c_j_e;
        self.m = 6;
        self.e[..3].copy_from_slice(t.as_slice());
        self.e[3..6].copy_from_slice(tu.as_slice());
        copy_block(&l, 6, self.n, &mut self.j, 0);
        copy_block(&l, 6, self.n, &mut self.j_desired, 0);
        self.px_per_unit = f64::NAN;
        Ok(())
    }

    /// Current/desired pixels for telemetry, and the RMS pixel error.
    fn fill_image_px(&mut self, sensor: &Observation) {
        let points = sensor.points;
        self.n_points = points.len();
        let cam = sensor.camera;
        let mut sq = 0.0;
        for (i, p) in points.iter().enumerate() {
            self.points_px[i] = [p.u_px, p.v_px];
            if self.config.kind == TaskKind::Pbvs {
                let o_p = sensor.o_p_points_m[i];
                let d = cam.project_from(&self.config.cd_m_o, &Point3::new(o_p[0], o_p[1], o_p[2]));
                self.desired_px[i] = [d.u, d.v];
            }
            let (du, dv) = (
                p.u_px - self.desired_px[i][0],
                p.v_px - self.desired_px[i][1],
            );
            sq += du * du + dv * dv;
        }
        self.error_px = if points.is_empty() {
            f64::NAN
        } else {
            (sq / points.len() as f64).sqrt()
        };
    }

    fn build_constraints(
        &mut self,
        sensor: &Observation,
        c_j_e: &Jacobian,
        f_m_e: &Isometry3<f64>,
        f_j_e: &Jacobian,
    ) {
        let n = self.n;
        let mut p = 0;
        for i in 0..n {
            self.c_s[p] = self.q[i];
            self.c_lower[p] = self.q_min[i];
            self.c_upper[p] = self.q_max[i];
            self.c_kind[p] = ConstraintKind::Joint;
            for c in 0..n {
                self.c_j[(p, c)] = if c == i { 1.0 } else { 0.0 };
            }
            p += 1;
        }
        if self.config.visibility_constraints {
            let cam = sensor.camera;
            for pt in sensor.points {
                let l = interaction::point_uv(cam.px, cam.py, pt.x, pt.y, pt.z_m) * c_j_e;
                p = self.push_uv(
                    p,
                    [pt.u_px, pt.v_px],
                    &cam,
                    &l,
                    ConstraintKind::ImageEyeInHand,
                );
            }
        }
        if self.config.eye_to_hand_constraints && !sensor.markers.is_empty() {
            p = self.push_markers(p, sensor, f_m_e, f_j_e);
        }
        self.p = p;
    }

    /// Appends the u and v rows of one image point with the image bounds.
    fn push_uv(
        &mut self,
        p: usize,
        uv: [f64; 2],
        cam: &Camera,
        j_uv: &SMatrix<f64, 2, MAX_DOF>,
        kind: ConstraintKind,
    ) -> usize {
        let bounds = [cam.width, cam.height];
        for k in 0..2 {
            self.c_s[p + k] = uv[k];
            self.c_lower[p + k] = 0.0;
            self.c_upper[p + k] = bounds[k];
            self.c_kind[p + k] = kind;
        }
        copy_block(j_uv, 2, self.n, &mut self.c_j, p);
        p + 2
    }

    /// Eye-to-hand markers: ṗ_fc = fcRf (v_e + ω_e × fRe e_p), then the
    /// perspective projection's Jacobian in pixels.
    fn push_markers(
        &mut self,
        mut p: usize,
        sensor: &Observation,
        f_m_e: &Isometry3<f64>,
        f_j_e: &Jacobian,
    ) -> usize {
        let cam = sensor.fixed_camera;
        let fc_r_f = sensor.f_r_fc.transpose();
        for (k, mk) in sensor.markers.iter().enumerate() {
            let e_p = sensor.e_p_markers_m[k];
            let f_p = f_m_e.rotation * Vector3::new(e_p[0], e_p[1], e_p[2]);
            // [I  −[fRe e_p]×] maps (v_e, ω_e) to the marker's velocity.
            let mut lever = SMatrix::<f64, 3, 6>::zeros();
            lever
                .fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&Matrix3::identity());
            lever
                .fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(-twist::skew(&f_p)));
            let z = mk.z_m.max(1e-6);
            let proj = SMatrix::<f64, 2, 3>::new(
                cam.px / z,
                0.0,
                -cam.px * mk.x / z,
                0.0,
                cam.py / z,
                -cam.py * mk.y / z,
            );
            let j_uv = proj * fc_r_f * lever * f_j_e;
            p = self.push_uv(
                p,
                [mk.u_px, mk.v_px],
                &cam,
                &j_uv,
                ConstraintKind::ImageEyeToHand,
            );
        }
        p
    }

    fn build_occluder(&mut self, sensor: &Observation, c_j_e: &Jacobian) {
        self.occluder = None;
        let Some(c) = sensor.occluder.filter(|c| c.z_m > 0.0) else {
            return;
        };
        let l_o = interaction::point_xy(c.x, c.y, c.z_m) * c_j_e;
        copy_block(&l_o, 2, self.n, &mut self.j_o, 0);
        for (i, pt) in sensor.points.iter().enumerate() {
            self.points_xy[2 * i] = pt.x;
            self.points_xy[2 * i + 1] = pt.y;
            let l = interaction::point_xy(pt.x, pt.y, pt.z_m.max(1e-6)) * c_j_e;
            copy_block(&l, 2, self.n, &mut self.j_points, 2 * i);
        }
        self.occluder = Some([c.x, c.y]);
    }

    /// Moves a task built at the joint state of a camera frame's exposure
    /// to the joint state now: the robot state and the joint constraints
    /// take `q_now`; with `Joint` prediction every feature with a Jacobian
    /// (the task, the constrained image features, the occluder's view)
    /// moves by J (q_now − q_exp) (see `prediction`). L and J stay those of
    /// the exposure instant. Entries of `q_now` beyond the task's joints are
    /// ignored.
    pub fn advance_to(&mut self, q_now: &[f64], prediction: FeaturePrediction) {
        let n = self.n.min(q_now.len());
        let mut dq = [0.0; MAX_DOF];
        for i in 0..n {
            dq[i] = q_now[i] - self.q[i];
            self.q[i] = q_now[i];
            // The joint constraints are the first n rows (build_constraints).
            self.c_s[i] = q_now[i];
        }
        if prediction == FeaturePrediction::None {
            return;
        }
        let dq = &dq[..n];
        let (m, p) = (self.m, self.p);
        predict_first_order(&mut self.e[..m], self.j.as_ref().submatrix(0, 0, m, n), dq);
        if p > n {
            let rows = self.c_j.as_ref().submatrix(n, 0, p - n, n);
            predict_first_order(&mut self.c_s[n..p], rows, dq);
        }
        if let Some(x_o) = self.occluder.as_mut() {
            predict_first_order(x_o, self.j_o.as_ref().submatrix(0, 0, 2, n), dq);
            let k = 2 * self.n_points;
            let j_points = self.j_points.as_ref().submatrix(0, 0, k, n);
            predict_first_order(&mut self.points_xy[..k], j_points, dq);
        }
        if self.config.kind == TaskKind::Ibvs {
            self.predicted_px();
        }
    }

    /// Telemetry's pixels from the predicted IBVS error: u − u* = px (x − x*).
    fn predicted_px(&mut self) {
        let k = self.n_points;
        if k == 0 {
            return;
        }
        let mut sq = 0.0;
        for i in 0..k {
            let du = self.focal_px[0] * self.e[2 * i];
            let dv = self.focal_px[1] * self.e[2 * i + 1];
            self.points_px[i] = [self.desired_px[i][0] + du, self.desired_px[i][1] + dv];
            sq += du * du + dv * dv;
        }
        self.error_px = (sq / k as f64).sqrt();
    }

    /// The law's view of the last build.
    pub fn input(&self, time_s: f64, dt_s: f64) -> TickInput<'_> {
        let (n, m, p) = (self.n, self.m, self.p);
        let k = 2 * self.n_points;
        TickInput {
            time_s,
            dt_s,
            task: Task {
                e: &self.e[..m],
                j: self.j.as_ref().submatrix(0, 0, m, n),
                j_desired: self.j_desired.as_ref().submatrix(0, 0, m, n),
                px_per_unit: self.px_per_unit,
            },
            robot: RobotState {
                q: &self.q[..n],
                q_min: &self.q_min[..n],
                q_max: &self.q_max[..n],
                e_j_e: self.e_j_e.as_ref().submatrix(0, 0, 6, n),
            },
            constraints: Constraints {
                s: &self.c_s[..p],
                lower: &self.c_lower[..p],
                upper: &self.c_upper[..p],
                kind: &self.c_kind[..p],
                j: self.c_j.as_ref().submatrix(0, 0, p, n),
            },
            occluder: self.occluder.map(|x_o| OccluderView {
                x_o,
                j_o: self.j_o.as_ref().submatrix(0, 0, 2, n),
                points: &self.points_xy[..k],
                j_points: self.j_points.as_ref().submatrix(0, 0, k, n),
            }),
        }
    }
}

/// Lengths within capacity and equal where they pair up, and cameras that
/// project (positive focal lengths and image sizes).
fn check_shapes(joint: &Joints, sensor: &Observation) -> Result<(), TaskError> {
    let n = joint.q.len();
    let usable = |c: &Camera| c.px > 0.0 && c.py > 0.0 && c.width > 0.0 && c.height > 0.0;
    let ok = n <= MAX_DOF
        && joint.q_min.len() == n
        && joint.q_max.len() == n
        && sensor.points.len() <= MAX_POINTS
        && sensor.o_p_points_m.len() == sensor.points.len()
        && sensor.markers.len() <= MAX_MARKERS
        && sensor.e_p_markers_m.len() == sensor.markers.len()
        && usable(&sensor.camera)
        && (sensor.markers.is_empty() || usable(&sensor.fixed_camera));
    if ok {
        Ok(())
    } else {
        Err(TaskError::Malformed)
    }
}

/// Copies the first `n` columns of a `rows × MAX_DOF` block into `out` at `row0`.
fn copy_block<const R: usize>(
    block: &SMatrix<f64, R, MAX_DOF>,
    rows: usize,
    n: usize,
    out: &mut Mat<f64>,
    row0: usize,
) {
    for r in 0..rows {
        for c in 0..n {
            out[(row0 + r, c)] = block[(r, c)];
        }
    }
}
