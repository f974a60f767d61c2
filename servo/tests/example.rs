//! The crate's opening example (`examples/panda_ibvs.rs`) runs and its
//! command serves the task: the image error decreases to first order.

#[path = "../examples/panda_ibvs.rs"]
#[allow(dead_code)] // its `main` is the example's, not the test's
mod panda_ibvs;

#[test]
fn the_example_command_reduces_the_image_error() {
    let (dq, report, task) = panda_ibvs::step().expect("the example builds a task and a command");
    assert_eq!(dq.len(), 7, "the Panda has 7 joints");
    assert!(dq.iter().all(|v| v.is_finite()), "{dq:?}");
    assert_eq!(report.task_rank, 6, "4 points constrain the 6 camera dof");
    let input = task.input(0.0, 1e-3);
    let (e, j) = (input.task.e, input.task.j);
    assert_eq!(e.len(), 8, "2 rows per point");
    assert!(report.error_norm > 1e-2, "the start is away from the goal");
    // ė = J q̇ = −λ J J⁺ e: after 10 ms at this command the error is
    // smaller, by at most λ‖e‖ dt (the part of e in J's range decays at
    // rate λ; gpm's null-space motion leaves the main task alone).
    let dt = 0.01;
    let after: f64 = (0..e.len())
        .map(|r| {
            let de: f64 = (0..dq.len()).map(|c| j[(r, c)] * dq[c]).sum();
            (e[r] + de * dt).powi(2)
        })
        .sum::<f64>()
        .sqrt();
    let fastest = report.error_norm * (1.0 - report.lambda * dt);
    assert!(after < report.error_norm, "{after} ≥ {}", report.error_norm);
    assert!(
        after > fastest - 1e-9,
        "decreases faster than λ allows: {after} < {fastest}"
    );
}
