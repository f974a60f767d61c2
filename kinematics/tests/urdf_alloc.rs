//! A URDF robot's fMe, fJe and eJe allocate nothing: a counting global
//! allocator around their evaluation, after the chain was loaded.
//!
//! One `#[test]` only: the counter is per thread, but one test keeps the
//! measurement free of the harness's own work.

use alloc_counter::allocations;
use kinematics::{camera_jacobian, Robot, UrdfRobot, MAX_DOF};
use std::hint::black_box;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn forward_kinematics_and_jacobians_of_a_urdf_chain_allocate_nothing() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/panda/panda.urdf");
    let before_load = allocations();
    let robot = UrdfRobot::from_file(path, "panda_link0", "panda_hand_tcp").expect("Panda");
    assert!(
        allocations() > before_load,
        "the counter must see the allocations of loading (else it counts nothing)"
    );
    let e_m_c = robot.e_m_link("panda_hand_tcp").expect("tcp");
    let robot: &dyn Robot = &robot;
    let mut q = [0.0; MAX_DOF];
    let before = allocations();
    for k in 0..1000 {
        q[k % robot.dof()] += 1e-3;
        black_box(robot.f_m_e(black_box(&q)));
        black_box(robot.f_j_e(black_box(&q)));
        black_box(robot.e_j_e(black_box(&q)));
        black_box(camera_jacobian(robot, black_box(&q), &e_m_c));
    }
    let during = allocations() - before;
    assert_eq!(
        during, 0,
        "1000 evaluations of fMe, fJe, eJe, cJe allocated {during} times"
    );
}
