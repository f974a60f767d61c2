//! Shared helpers for the kinematics tests: seeded random draws and finite
//! differences of poses.

#![allow(dead_code)]

use kinematics::nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3, Vector6};
use kinematics::{Robot, MAX_DOF};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// A reproducible generator.
pub fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

/// A configuration drawn uniformly within the robot's limits (zero beyond dof).
pub fn random_q(robot: &dyn Robot, rng: &mut StdRng) -> [f64; MAX_DOF] {
    let (lo, hi) = (robot.q_min(), robot.q_max());
    let mut q = [0.0; MAX_DOF];
    for i in 0..robot.dof() {
        q[i] = rng.gen_range(lo[i]..=hi[i]);
    }
    q
}

/// A vector with components uniform in [−a, a].
pub fn random_vec3(rng: &mut StdRng, a: f64) -> Vector3<f64> {
    Vector3::new(
        rng.gen_range(-a..=a),
        rng.gen_range(-a..=a),
        rng.gen_range(-a..=a),
    )
}

/// A unit axis uniform on the sphere.
pub fn random_axis(rng: &mut StdRng) -> Vector3<f64> {
    loop {
        let v = random_vec3(rng, 1.0);
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

/// A rotation of angle uniform in [0, max_angle] about a random axis.
pub fn random_rotation(rng: &mut StdRng, max_angle: f64) -> UnitQuaternion<f64> {
    let angle = rng.gen_range(0.0..=max_angle);
    UnitQuaternion::from_scaled_axis(random_axis(rng) * angle)
}

/// A pose with translation components in [−a, a] and angle in [0, max_angle].
pub fn random_pose(rng: &mut StdRng, a: f64, max_angle: f64) -> Isometry3<f64> {
    Isometry3::from_parts(random_vec3(rng, a).into(), random_rotation(rng, max_angle))
}

/// A twist with linear part in [−a, a]³ (m/s) and angular part in [−w, w]³ (rad/s).
pub fn random_twist(rng: &mut StdRng, a: f64, w: f64) -> Vector6<f64> {
    let v = random_vec3(rng, a);
    let o = random_vec3(rng, w);
    Vector6::new(v.x, v.y, v.z, o.x, o.y, o.z)
}

/// A point in front of a camera, Z ∈ [0.3, 2] m, |X|, |Y| ≤ Z/2.
pub fn random_point_in_front(rng: &mut StdRng) -> Point3<f64> {
    let z = rng.gen_range(0.3..=2.0);
    Point3::new(
        rng.gen_range(-0.5 * z..=0.5 * z),
        rng.gen_range(-0.5 * z..=0.5 * z),
        z,
    )
}

/// The vector ω of a skew-symmetric [ω]× (antisymmetrised first).
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// Central-difference twist of a pose path m(s) at s = 0, h the step:
/// (ṗ, ω) in the base frame (spatial ω, from Ṙ Rᵀ) when `body` is false,
/// (Rᵀ ṗ, Rᵀ ω) in the moving frame (from Rᵀ Ṙ) when true.
pub fn fd_twist(m: impl Fn(f64) -> Isometry3<f64>, h: f64, body: bool) -> Vector6<f64> {
    let (mp, m0, mm) = (m(h), m(0.0), m(-h));
    let r0 = m0.rotation.to_rotation_matrix().into_inner();
    let dr = (mp.rotation.to_rotation_matrix().into_inner()
        - mm.rotation.to_rotation_matrix().into_inner())
        / (2.0 * h);
    let dp = (mp.translation.vector - mm.translation.vector) / (2.0 * h);
    let (v, w) = if body {
        (r0.transpose() * dp, vee(&(r0.transpose() * dr)))
    } else {
        (dp, vee(&(dr * r0.transpose())))
    };
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// Largest absolute entry.
pub fn max_abs<const R: usize, const C: usize>(
    m: &kinematics::nalgebra::SMatrix<f64, R, C>,
) -> f64 {
    m.iter().fold(0.0_f64, |a, x| a.max(x.abs()))
}
