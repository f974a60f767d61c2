//! scratch
use daemon::task::TaskKind;
use experiments::{Sim, SimConfig};
use kinematics::twist;

fn run(scheme: &str, c_t_o: [f64; 3], c_tu_o: [f64; 3], verbose: bool) -> (experiments::Outcome, usize) {
    let mut cfg = SimConfig::new(scheme);
    cfg.plant.target.c_t_o_m = c_t_o;
    cfg.plant.target.c_thetau_o_rad = c_tu_o;
    cfg.plant.fixed_camera.enabled = false;
    cfg.task.kind = TaskKind::Pbvs;
    cfg.task.eye_to_hand_constraints = false;
    let mut sim = Sim::new(cfg).unwrap();
    let mut first = None;
    let o = sim.run(20000, 0.5, |r| {
        if first.is_none() { first = Some(r.visible_points); }
        if verbose && r.tick % 1000 == 0 {
        println!("{:6} e={:.4} px={:.2} vis={} act={} w={:.3} a={:.3} lam={:.3} dq={:?} pts={:?}", r.tick, r.error_norm, r.error_px, r.visible_points, r.active_constraints, r.max_weight, r.alpha, r.lambda, r.dq.map(|x| (x*1e4).round()/1e4), &r.points_px[..4].iter().map(|p| [p[0].round(), p[1].round()]).collect::<Vec<_>>());
    }});
    (o, first.unwrap())
}

#[test]
fn explore() {
    for x in [-0.1, 0.0, 0.1] { for y in [-0.08, 0.0, 0.08] { for z in [0.6, 0.8] {
    for rx in [-0.6, 0.0, 0.6] { for ry in [-0.6, 0.0, 0.6] { for rz in [0.0, 1.0] {
        let (o, first) = run("classic", [x, y, z], [rx, ry, rz], false);
        if first == 4 && o.min_visible_points < 4 && o.converged && !o.limit_hit {
            let (w, _) = run("weighted", [x, y, z], [rx, ry, rz], false);
            println!("{:?} {:?}: classic minvis={} ticks={} | weighted conv={} minvis={} ticks={} e={:.3} hit={} w={:.3}", [x,y,z], [rx,ry,rz], o.min_visible_points, o.ticks, w.converged, w.min_visible_points, w.ticks, w.final_error_px, w.limit_hit, w.max_weight);
        }
    }}}}}}
}
