//! The `--quick` form of every paper scenario runs and shows the paper's
//! headline claim (full sweeps are not run here). Each test drives the
//! scenario's typed results; the last one runs every scenario end to end
//! through `Scenario::run` and checks the files it writes.

use experiments::scenarios::{self, kermorgant2011, kermorgant2014, mansard2005, marchand1996};

#[test]
fn marchand_point_without_avoidance_reaches_a_limit_while_every_strategy_converges_inside() {
    use marchand1996::Strategy;
    let runs = marchand1996::point(true).expect("point runs");
    let get = |s: Strategy| runs.iter().find(|r| r.strategy == s).expect("run present");
    let none = get(Strategy::None);
    assert!(
        none.limit_hit,
        "centring the point without avoidance drives a joint into its hard limit (joints {:?})",
        none.joints_at_limit
    );
    for s in [Strategy::Position, Strategy::Velocity, Strategy::Thresholds] {
        let r = get(s);
        assert!(
            r.converged && !r.limit_hit,
            "{} converges below 1 px without touching a limit: converged {}, error {:.2} px, limits {:?}",
            s.name(),
            r.converged,
            r.final_error_px,
            r.joints_at_limit
        );
    }
    let thr = get(Strategy::Thresholds);
    for i in 0..6 {
        let start = thr.trace.column(&format!("distance{}", i + 1))[0];
        let end = thr.final_distance[i];
        if start.abs() > 0.8 {
            assert!(
                end.abs() < start.abs() && end.abs() < 0.9,
                "with activation thresholds joint {} moves from {start:.3} back towards the ±0.8 thresholds: ends at {end:.3}",
                i + 1
            );
        }
    }
    let vel = get(Strategy::Velocity);
    assert!(
        vel.h_s_end > vel.h_s_start,
        "with the velocity specification h_s increases (Fig. 4b): {} → {}",
        vel.h_s_start,
        vel.h_s_end
    );
}

#[test]
fn marchand_object_with_singularity_avoidance_converges_and_leaves_q5_90_degrees() {
    use marchand1996::Strategy;
    let runs = marchand1996::object(true).expect("object runs");
    let none = runs
        .iter()
        .find(|r| r.strategy == Strategy::None)
        .expect("none");
    let global = runs
        .iter()
        .find(|r| r.strategy == Strategy::Global)
        .expect("global");
    assert!(
        none.limit_hit,
        "without avoidance a joint reaches its limit"
    );
    assert!(
        global.converged && !global.limit_hit,
        "thresholds + K/det converges without a limit: converged {}, limits {:?}",
        global.converged,
        global.joints_at_limit
    );
    let q5 = global.q_final_paper_units[4];
    assert!(
        (q5 - 90.0).abs() > 3.0,
        "q5 leaves the wrist singularity at 90°: ends at {q5:.1}°"
    );
}

#[test]
fn mansard_full_rank_gpm_ends_at_the_limit_while_directional_avoids_it() {
    let r = mansard2005::full_rank(true).expect("full-rank runs");
    let max =
        |t: &experiments::report::Table, c: &str| t.column(c).iter().fold(0.0f64, |m, v| m.max(*v));
    assert_eq!(
        max(&r.gpm.trace, "projector_rank"),
        0.0,
        "the classical projector of a full-rank task is null"
    );
    assert!(
        r.gpm.limit_hit,
        "gpm reaches the narrowed limit of joint {}",
        r.joint + 1
    );
    assert!(
        r.directional.converged && !r.directional.limit_hit,
        "directional converges without reaching the limit: converged {}, hit {}",
        r.directional.converged,
        r.directional.limit_hit
    );
    assert!(
        max(&r.directional.trace, "projector_rank") > 0.0,
        "P_z frees directions while the error is not zero"
    );
}

#[test]
fn mansard_occlusion_is_avoided_by_the_directional_projector_only() {
    use mansard2005::Projector;
    let p = mansard2005::OCCLUDER_PERIOD_S;
    let none = mansard2005::occlusion_run(Projector::None, p, 30.0).expect("none");
    let classical = mansard2005::occlusion_run(Projector::Classical, p, 30.0).expect("classical");
    let directional =
        mansard2005::occlusion_run(Projector::Directional, p, 30.0).expect("directional");
    assert!(none.occluded, "without avoidance the target is occluded");
    assert!(
        classical.occluded,
        "the classical projector is not fast enough at this occluder speed (paper, Fig. 6a)"
    );
    assert!(
        !directional.occluded && directional.converged,
        "the directional projector avoids the occlusion and converges: occluded {}, converged {}",
        directional.occluded,
        directional.converged
    );
}

#[test]
fn kermorgant2011_rotation_avoids_one_and_two_limits_that_ibvs_alone_reaches() {
    let r = kermorgant2011::rotation(true).expect("rotation runs");
    assert!(
        r.no_avoidance.limit_hit,
        "IBVS alone retreats into joint 1's limit"
    );
    for run in [&r.one_limit, &r.two_limits] {
        assert!(
            run.converged && !run.limit_hit,
            "{}: converged without reaching a limit (converged {}, hit {})",
            run.name,
            run.converged,
            run.limit_hit
        );
    }
    let two = &r.two_limits;
    let z = servo::weights::Zones::new(two.q_min[1], two.q_max[1], 0.1, 0.05);
    let (lo, hi) = two.joint_extremes(1);
    assert!(
        lo < z.safe_lower || hi > z.safe_upper,
        "in run 3 joint 2 enters its unsafe area ({lo:.4}..{hi:.4} vs safe {:.4}..{:.4})",
        z.safe_lower,
        z.safe_upper
    );
    assert!(
        r.one_limit.last_active_s(0) < r.one_limit.time_s,
        "joint 1's weight returns to zero before the end (C1 → C2)"
    );
}

#[test]
fn kermorgant2011_quick_sweep_converges_at_least_as_often_as_the_paper() {
    let runs = kermorgant2011::sweep(true, 2, false);
    let c = kermorgant2011::SweepCounts::of(&runs);
    assert_eq!(
        c.runs,
        kermorgant2011::SWEEP_QUICK_COUNT,
        "the quick sample size"
    );
    let rate = (c.direct + c.escaped) as f64 / c.runs as f64;
    assert!(
        rate >= 636.0 / 690.0,
        "converged (directly or after an escape) in {rate:.3} of the runs, the paper in 0.922: {c:?}"
    );
    assert_eq!(
        c.limit_hits, 0,
        "strict avoidance never reaches a hard limit"
    );
}

#[test]
fn kermorgant2011_viper_runs_converge_from_unsafe_starts_without_reaching_a_limit() {
    let r = kermorgant2011::viper(true).expect("viper runs");
    for (run, q0, unsafe_paper) in [
        (
            &r.rotation,
            kermorgant2011::VIPER_Q0_ROTATION,
            vec![2, 5, 6],
        ),
        (
            &r.complex,
            kermorgant2011::VIPER_Q0_COMPLEX,
            vec![1, 2, 3, 5, 6],
        ),
    ] {
        assert_eq!(
            kermorgant2011::unsafe_joints(&q0, &run.q_min, &run.q_max),
            unsafe_paper,
            "{}: unsafe joints at the start as in the paper",
            run.name
        );
        assert!(
            run.converged && !run.limit_hit,
            "{}: converged {}, limit hit {}",
            run.name,
            run.converged,
            run.limit_hit
        );
    }
}

#[test]
fn kermorgant2014_wall_gives_h_min_1_and_the_adaptive_gain_removes_oscillations() {
    let r = kermorgant2014::wall(true).expect("wall runs");
    assert!(
        (r.minimal_x1.h_min_start - 1.0).abs() < 1e-9,
        "h_min = 1 at x0 for x1 (eq. 42, 45): {}",
        r.minimal_x1.h_min_start
    );
    assert!(
        (r.minimal_x1.h_start - 0.5).abs() < 1e-9,
        "h = μ(2) h_min = 0.5: {}",
        r.minimal_x1.h_start
    );
    assert!(r.minimal_x1.converged, "the robot reaches x1 past the wall");
    assert_eq!(
        r.minimal_x2.h_min_start, 0.0,
        "self-avoidance towards x2: h_min = 0"
    );
    assert!(
        r.corridor_constant.oscillations > r.corridor_adaptive.oscillations,
        "the constant gain oscillates in the corridor ({}) more than the adaptive one ({})",
        r.corridor_constant.oscillations,
        r.corridor_adaptive.oscillations
    );
}

#[test]
fn kermorgant2014_quick_sweep_keeps_the_visibility_in_at_least_98_percent() {
    let runs = kermorgant2014::sweep(true, 2, false);
    let vis = kermorgant2014::VariantCounts::of(&runs, kermorgant2014::Variant::Visibility);
    let n = kermorgant2014::SWEEP_QUICK_POSES;
    assert_eq!(vis.runs, n * (n - 1), "every ordered pose pair");
    assert!(
        vis.rate() >= 0.98,
        "PBVS + eye-in-hand visibility converges with the object in view in {:.3} of the runs",
        vis.rate()
    );
    assert!(
        vis.max_weight < 20.0,
        "largest weight {} < 20",
        vis.max_weight
    );
}

#[test]
fn every_scenario_writes_its_report_csv_and_small_figures() {
    let root = std::env::temp_dir().join(format!("servod-experiments-{}", std::process::id()));
    for s in scenarios::all() {
        let dir = root.join(s.name);
        let report = s
            .run(&scenarios::RunOptions::quick(&dir))
            .unwrap_or_else(|e| panic!("{} --quick failed: {e:#}", s.name));
        let md = std::fs::read_to_string(dir.join("report.md")).expect("report.md written");
        assert!(
            md.contains("## Paper vs measured") && !report.comparisons.is_empty(),
            "{}: the report has a paper-vs-measured table",
            s.name
        );
        assert!(!report.csv.is_empty(), "{}: at least one CSV", s.name);
        assert!(
            !report.figures.is_empty(),
            "{}: at least one figure",
            s.name
        );
        for f in &report.figures {
            let len = std::fs::metadata(dir.join(&f.file))
                .unwrap_or_else(|e| panic!("{}: {} missing: {e}", s.name, f.file))
                .len();
            assert!(
                len <= 100_000,
                "{}: {} is {len} bytes (> 100 kB)",
                s.name,
                f.file
            );
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}
