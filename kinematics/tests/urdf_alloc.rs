//! A URDF robot's fMe, fJe and eJe allocate nothing: a counting global
//! allocator around their evaluation, after the chain was loaded.
//!
//! One `#[test]` only: the counter is per thread, but one test keeps the
//! measurement free of the harness's own work.

use kinematics::{camera_jacobian, Robot, UrdfRobot, MAX_DOF};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count_one() {
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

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
