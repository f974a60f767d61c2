//! The Adept Viper s850 as ViSP models it (vpViper850): standard DH, metres.
//!
//! | joint | a (m) | d (m) | α | θ |
//! |---|---|---|---|---|
//! | 1 | a1 = 0.075 | d1 = 0.335 | −π/2 | q1 |
//! | 2 | a2 = 0.365 | 0 | 0 | q2 |
//! | 3 | a3 = 0.090 | 0 | −π/2 | q3 − π |
//! | 4 | 0 | d4 = 0.405 | π/2 | q4 |
//! | 5 | 0 | 0 | −π/2 | q5 |
//! | 6 | 0 | 0 | 0 | q6 − π |
//!
//! then d6 = 0.1816 along z to the tool-changer flange (the end-effector frame e).
//!
//! Each row is the standard DH transform Rz(θ) Tz(d) Tx(a) Rx(α). At q = 0
//! the flange sits at (0.35, 0, 0.9216) m with the base orientation. ViSP's
//! 5–6 coupling factor acts on motor positions only and is not part of the
//! joint-space model (vpViper::getCoupl56). The Jacobians are the geometric
//! ones of the flange origin (vpViper::get_fJe / get_eJe).

use crate::robot::{
    e_j_e_from_f_j_e, revolute_f_j_e, Jacobian, JointKind, Robot, MAX_DOF, MAX_LINK_FRAMES,
};
use crate::twist::rxyz;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// a1, m.
pub const A1: f64 = 0.075;
/// d1, m.
pub const D1: f64 = 0.335;
/// a2, m.
pub const A2: f64 = 0.365;
/// a3, m.
pub const A3: f64 = 0.090;
/// d4, m.
pub const D4: f64 = 0.405;
/// d6 = 0.080 + 0.1016 m: wrist centre to the tool-changer flange.
pub const D6: f64 = 0.1816;

/// One DH row with exact sin α / cos α (α ∈ {0, ±π/2}) and the θ offset.
struct DhRow {
    a: f64,
    d: f64,
    sin_alpha: f64,
    cos_alpha: f64,
    theta_offset: f64,
}

const fn row(a: f64, d: f64, sin_alpha: f64, cos_alpha: f64, theta_offset: f64) -> DhRow {
    DhRow {
        a,
        d,
        sin_alpha,
        cos_alpha,
        theta_offset,
    }
}

/// Number of joints.
const DOF: usize = 6;

impl DhRow {
    /// Rz(θ) Tz(d) Tx(a) Rx(α) with θ = q + offset, as (rotation, translation).
    fn transform(&self, q: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let (st, ct) = (q + self.theta_offset).sin_cos();
        let (sa, ca) = (self.sin_alpha, self.cos_alpha);
        let r = Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca);
        (r, Vector3::new(self.a * ct, self.a * st, self.d))
    }
}

fn isometry(r: &Matrix3<f64>, t: &Vector3<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(*t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r)),
    )
}

/// The table of the module doc, rows 1–6: (a, d, sin α, cos α, θ − q).
#[rustfmt::skip]
const DH: [DhRow; DOF] = [
    row(A1,  D1,  -1.0, 0.0, 0.0), // α = −π/2
    row(A2,  0.0,  0.0, 1.0, 0.0), // α = 0
    row(A3,  0.0, -1.0, 0.0, -PI), // α = −π/2, θ = q3 − π
    row(0.0, D4,   1.0, 0.0, 0.0), // α = π/2
    row(0.0, 0.0, -1.0, 0.0, 0.0), // α = −π/2
    row(0.0, 0.0,  0.0, 1.0, -PI), // α = 0, θ = q6 − π
];

/// Joint axes and origins along the chain, all in the base frame.
struct Chain {
    /// z_{i-1}: axis of joint i.
    z: [Vector3<f64>; DOF],
    /// p_{i-1}: origin of frame i − 1.
    p: [Vector3<f64>; DOF],
    /// fRe.
    f_r_e: Matrix3<f64>,
    /// Flange origin f_t_e.
    f_t_e: Vector3<f64>,
}

fn chain(q: &[f64; MAX_DOF]) -> Chain {
    let mut r = Matrix3::identity();
    let mut t = Vector3::zeros();
    let mut z = [Vector3::zeros(); DOF];
    let mut p = [Vector3::zeros(); DOF];
    for (i, (row, qi)) in DH.iter().zip(q.iter()).enumerate() {
        z[i] = r.column(2).into_owned();
        p[i] = t;
        let (r_i, t_i) = row.transform(*qi);
        t += r * t_i;
        r *= r_i;
    }
    let f_t_e = t + r.column(2) * D6;
    Chain {
        z,
        p,
        f_r_e: r,
        f_t_e,
    }
}

/// Default maximum joint speeds (rad/s): ViSP's vpRobotViper850 saturates
/// every joint at vpRobot's default maximum rotation velocity, 0.7 rad/s
/// (joint 6 has its own setting, equal by default). Zero beyond joint 6.
pub const DQ_MAX_VISP: [f64; MAX_DOF] = [0.7, 0.7, 0.7, 0.7, 0.7, 0.7, 0.0];

/// Hardware maximum joint speeds (rad/s) as listed for the Adept Viper s850
/// (328, 300, 375, 375, 375, 600 °/s). Quoted from the manufacturer's
/// specification as recalled, not checked against it here: use for
/// experiments, not as a safety bound.
pub const DQ_MAX_DATASHEET: [f64; MAX_DOF] = [
    328.0 * PI / 180.0,
    300.0 * PI / 180.0,
    375.0 * PI / 180.0,
    375.0 * PI / 180.0,
    375.0 * PI / 180.0,
    600.0 * PI / 180.0,
    0.0,
];

/// The Viper s850 with configurable joint limits and maximum speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Viper850 {
    pub q_min: [f64; MAX_DOF],
    pub q_max: [f64; MAX_DOF],
    pub dq_max: [f64; MAX_DOF],
}

impl Default for Viper850 {
    /// ViSP's limits: J1 ±170°, J2 [−190°, 45°], J3 [−29°, 256°], J4 ±190°,
    /// J5 ±120°, J6 ±360° (vpViper850 software limits), and `DQ_MAX_VISP`.
    fn default() -> Self {
        let deg = PI / 180.0;
        Self {
            q_min: [
                -170.0 * deg,
                -190.0 * deg,
                -29.0 * deg,
                -190.0 * deg,
                -120.0 * deg,
                -360.0 * deg,
                0.0,
            ],
            q_max: [
                170.0 * deg,
                45.0 * deg,
                256.0 * deg,
                190.0 * deg,
                120.0 * deg,
                360.0 * deg,
                0.0,
            ],
            dq_max: DQ_MAX_VISP,
        }
    }
}

impl Viper850 {
    /// End-effector → default camera transform eMc: t = (−0.0456, −0.0013,
    /// 0.001) m, R = Rxyz(0.15°, 1.28°, −90.8°) (vpViper850's PTGrey Flea2
    /// camera, projection without distortion).
    pub fn e_m_c_default() -> Isometry3<f64> {
        let deg = PI / 180.0;
        let e_r_c: Rotation3<f64> = rxyz(0.15 * deg, 1.28 * deg, -90.8 * deg);
        Isometry3::from_parts(
            Translation3::new(-0.0456, -0.0013, 0.001),
            UnitQuaternion::from_rotation_matrix(&e_r_c),
        )
    }
}

impl Robot for Viper850 {
    fn name(&self) -> &'static str {
        "viper850"
    }
    fn dof(&self) -> usize {
        DOF
    }
    fn joint_kind(&self, _i: usize) -> JointKind {
        JointKind::Revolute
    }
    crate::limits_from_fields!();
    fn f_m_e(&self, q: &[f64; MAX_DOF]) -> Isometry3<f64> {
        let c = chain(q);
        isometry(&c.f_r_e, &c.f_t_e)
    }
    /// The base, the DH frames 1–6 and the flange (frame 6 moved by d6).
    fn link_frames(
        &self,
        q: &[f64; MAX_DOF],
        out: &mut [Isometry3<f64>; MAX_LINK_FRAMES],
    ) -> usize {
        let (mut r, mut t) = (Matrix3::identity(), Vector3::zeros());
        out[0] = Isometry3::identity();
        for (i, (row, qi)) in DH.iter().zip(q.iter()).enumerate() {
            let (r_i, t_i) = row.transform(*qi);
            t += r * t_i;
            r *= r_i;
            out[i + 1] = isometry(&r, &t);
        }
        let n = DH.len() + 1;
        out[n] = isometry(&r, &(t + r.column(2) * D6));
        n + 1
    }
    /// Columns [z_{i-1} × (p_e − p_{i-1}); z_{i-1}] (all joints revolute).
    fn f_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        f_j_e_of(&chain(q))
    }
    fn e_j_e(&self, q: &[f64; MAX_DOF]) -> Jacobian {
        let c = chain(q);
        e_j_e_from_f_j_e(&c.f_r_e, &f_j_e_of(&c))
    }
}

fn f_j_e_of(c: &Chain) -> Jacobian {
    revolute_f_j_e(&c.z, &c.p, &c.f_t_e)
}

#[cfg(test)]
mod link_frame_tests {
    use super::*;

    fn configurations() -> impl Iterator<Item = [f64; MAX_DOF]> {
        (0..50).map(|k| {
            let mut q = [0.0; MAX_DOF];
            for (i, qi) in q.iter_mut().enumerate().take(6) {
                *qi = ((k * 7 + i * 13) as f64 * 0.37).sin() * 2.5;
            }
            q
        })
    }

    #[test]
    fn the_last_link_frame_is_f_m_e_and_the_inner_ones_carry_the_jacobian_axes() {
        let robot = Viper850::default();
        for q in configurations() {
            let mut frames = [Isometry3::identity(); MAX_LINK_FRAMES];
            let n = robot.link_frames(&q, &mut frames);
            assert_eq!(n, 8, "base, 6 DH frames, flange");
            let f_m_e = robot.f_m_e(&q);
            let d = frames[n - 1].inverse() * f_m_e;
            assert!(
                d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9,
                "last frame = fMe at {q:?}"
            );
            let c = chain(&q);
            for (i, frame) in frames.iter().take(6).enumerate() {
                let origin = frame.translation.vector;
                let axis = frame.rotation * Vector3::z();
                assert!((origin - c.p[i]).norm() < 1e-9, "origin of frame {i}");
                assert!((axis - c.z[i]).norm() < 1e-9, "axis of joint {}", i + 1);
            }
        }
    }
}
