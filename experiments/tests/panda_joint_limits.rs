//! The 7-joint experiment of issue 15 (`panda-joint-limits`): the Franka
//! Panda from its shipped URDF and camera mount, 4-point IBVS (rank 6, one
//! redundant DOF) from a start near q7's upper limit. Without avoidance a
//! joint runs into its hard limit; every avoidance scheme converges with
//! every joint clear of its limits.

use experiments::scenarios::panda::{self, SchemeRun, DOF};

/// A joint closer than this to a limit (fraction of its range) is at it.
const AT_LIMIT: f64 = 1e-3;
/// The avoiding schemes keep every joint at least this far (fraction of range).
const CLEARANCE: f64 = 0.01;

fn describe(s: &SchemeRun) -> String {
    let (j, d) = s.closest_joint();
    format!(
        "{}: converged {}, {:.1} s, final error {:.3} px, limit hit {}, closest q{} at {:.4} of its range",
        s.scheme,
        s.run.converged,
        s.run.time_s,
        s.run.final_error_px,
        s.run.limit_hit,
        j + 1,
        d
    )
}

#[test]
fn on_the_panda_classic_hits_a_joint_limit_and_gpm_directional_and_weighted_avoid_it() {
    let runs = panda::joint_limits(true).expect("the Panda runs");
    for s in &runs.runs {
        println!("{}", describe(s));
    }
    let classic = runs.get("classic");
    let (k, d) = classic.closest_joint();
    assert!(
        classic.run.limit_hit && d < AT_LIMIT,
        "without avoidance the plant stops a joint at its hard limit: {}",
        describe(classic)
    );
    let start_distance = classic
        .run
        .trace
        .column(&format!("limit_distance{}", k + 1))[0];
    assert!(
        start_distance < 0.1,
        "the joint that hits its limit (q{}) starts near it, inside the 10 % activation band: {start_distance:.3}",
        k + 1
    );
    for scheme in ["gpm", "directional", "weighted"] {
        let s = runs.get(scheme);
        assert_eq!(s.scheme, scheme, "{scheme} ran");
        assert!(
            s.run.converged && s.run.final_error_px < panda::CONVERGED_PX,
            "{scheme} completes the task: {}",
            describe(s)
        );
        assert!(
            !s.run.limit_hit,
            "{scheme} never reaches a hard limit: {}",
            describe(s)
        );
        let (j, d) = s.closest_joint();
        assert!(
            d > CLEARANCE,
            "{scheme} keeps every joint more than {:.0} % of its range from its limits: q{} came to {:.4}",
            100.0 * CLEARANCE,
            j + 1,
            d
        );
        assert!(
            s.min_distance[k] > classic.min_distance[k],
            "{scheme} keeps q{} farther from its limit than classic ({:.4} vs {:.4})",
            k + 1,
            s.min_distance[k],
            classic.min_distance[k]
        );
    }
    let gpm = runs.get("gpm");
    assert_eq!(
        gpm.max_projector_rank, 1.0,
        "7 joints under a rank-6 task leave gpm one free direction"
    );
    assert!(
        runs.get("directional").max_projector_rank > 1.0,
        "the directional projector frees more than the one redundant direction while e ≠ 0"
    );
    assert_eq!(DOF, 7, "the Panda has 7 joints");
}
