//! Closed loop on a 7-joint arm: the built-in Franka Panda (`panda_dh`) in
//! lockstep (plant and controller in process), 4-point IBVS from Franka's
//! ready pose, with every law. The 6-DOF task leaves one free direction:
//! `gpm` reports a projector of rank 1.

use experiments::{Sim, SimConfig, StepRow};

/// 1 kHz ticks: 30 s of simulated time at most.
const MAX_TICKS: u64 = 30_000;
/// Convergence: RMS image error below this, px.
const THRESHOLD_PX: f64 = 0.5;

fn panda(scheme: &str) -> SimConfig {
    let mut cfg = SimConfig::new(scheme);
    cfg.plant.robot = "panda_dh".into();
    cfg.plant.fixed_camera.enabled = false;
    cfg
}

fn run(cfg: SimConfig) -> (experiments::Outcome, Vec<StepRow>) {
    let mut sim = Sim::new(cfg).expect("valid simulation configuration");
    let mut rows = Vec::new();
    let out = sim.run(MAX_TICKS, THRESHOLD_PX, |r| rows.push(*r));
    (out, rows)
}

#[test]
fn every_law_servoes_the_seven_joint_panda_to_the_desired_image() {
    for scheme in ["classic", "gpm", "directional", "fusion", "weighted"] {
        let (out, rows) = run(panda(scheme));
        assert!(
            out.converged,
            "{scheme} on the Panda: not converged, final error {:.3} px after {} ticks",
            out.final_error_px, out.ticks
        );
        assert_eq!(out.fault_ticks, 0, "{scheme}: no faulted tick");
        assert!(!out.limit_hit, "{scheme}: no joint at a hard limit");
        assert!(
            rows.iter().any(|r| r.dq[6] != 0.0),
            "{scheme}: joint 7 is commanded"
        );
    }
}

#[test]
fn gpm_on_the_panda_keeps_one_free_direction_under_the_six_dof_task() {
    let (out, rows) = run(panda("gpm"));
    assert!(out.converged, "gpm converges on the Panda");
    let ranks: Vec<(u32, u32)> = rows
        .iter()
        .filter(|r| r.fault == 0)
        .map(|r| (r.task_rank, r.projector_rank))
        .collect();
    assert!(!ranks.is_empty(), "gpm computed ticks");
    assert!(
        ranks.iter().all(|&(t, p)| t == 6 && p >= 1),
        "4-point IBVS on 7 joints: task rank 6 and projector rank ≥ 1 at every tick, got {:?}",
        ranks.iter().find(|&&(t, p)| t != 6 || p < 1)
    );
}
