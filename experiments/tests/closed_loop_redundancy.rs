//! scratch
use experiments::{Sim, SimConfig};

fn run(scheme: &str, start: [f64; 3], end: Option<[f64; 3]>, params: &[(&str, f64)], verbose: bool) {
    let mut cfg = SimConfig::new(scheme);
    for (n, v) in params.iter().filter(|p| p.0 != "period") { cfg = cfg.param(n, *v); }
    if scheme == "directional" { cfg = cfg.choice("cost", "occlusion"); }
    cfg.plant.occluder.enabled = true;
    cfg.plant.occluder.o_p_start_m = start;
    cfg.plant.occluder.o_p_end_m = end;
    cfg.plant.occluder.period_s = params.iter().find(|p| p.0 == "period").map_or(4.0, |p| p.1);
    cfg.plant.fixed_camera.enabled = false;
    let mut sim = Sim::new(cfg).unwrap();
    let mut min_d = f64::INFINITY;
    let mut rows = 0;
    let o = sim.run(20000, 0.5, |r| {
        rows += 1;
    });
    let _ = rows;
    // replay for distance: recompute via a second sim
    let mut cfg = SimConfig::new(scheme);
    for (n, v) in params.iter().filter(|p| p.0 != "period") { cfg = cfg.param(n, *v); }
    if scheme == "directional" { cfg = cfg.choice("cost", "occlusion"); }
    cfg.plant.occluder.enabled = true;
    cfg.plant.occluder.o_p_start_m = start;
    cfg.plant.occluder.o_p_end_m = end;
    cfg.plant.occluder.period_s = params.iter().find(|p| p.0 == "period").map_or(4.0, |p| p.1);
    cfg.plant.fixed_camera.enabled = false;
    let mut sim = Sim::new(cfg).unwrap();
    for k in 0..o.ticks {
        let r = sim.step();
        let s = sim.plant.sensor_sample();
        let c = s.occluder.centre;
        for p in &s.points[..s.n_points as usize] {
            let d = ((p.u_px - c.u_px).powi(2) + (p.v_px - c.v_px).powi(2)).sqrt();
            min_d = min_d.min(d);
        }
        if verbose && k % 1000 == 0 {
            println!("{k} px={:.1} vis={} cost={:.4} occ=({:.0},{:.0}) pts={:?} rank={} free={}", r.error_px, r.visible_points, r.secondary_cost, c.u_px, c.v_px, &r.points_px[..4].iter().map(|p| [p[0].round(), p[1].round()]).collect::<Vec<_>>(), r.task_rank, r.projector_rank);
        }
    }
    println!("{scheme} {start:?} {end:?} {params:?}: conv={} ticks={} px={:.2} faults={} minvis={} min_d={:.1}px", o.converged, o.ticks, o.final_error_px, o.fault_ticks, o.min_visible_points, min_d);
}

#[test]
fn explore() {
    for y in [-0.05, 0.0, 0.05] { for z in [-0.15, -0.3] { for period in [4.0, 8.0] {
        let (a, b) = ([-0.35, y, z], [0.35, y, z]);
        run("classic", a, Some(b), &[("period", period)], false);
        for k in [0.05, 0.5, 2.0] {
            run("directional", a, Some(b), &[("period", period), ("k_occlusion", k)], false);
        }
    }}}
}
