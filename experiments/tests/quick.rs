//! WIP exploration
use experiments::scenarios::marchand1996::*;

#[test]
#[ignore]
fn explore_marchand() {
    let args: Vec<f64> = std::env::var("PT").unwrap_or("0.25,-0.15".into()).split(',').map(|s| s.parse().unwrap()).collect();
    let table = std::env::var("TABLE").unwrap_or("1".into());
    let (q0, strategies) = if table == "1" { (Q_INIT_TABLE1, vec![Strategy::None, Strategy::Position, Strategy::Velocity, Strategy::Thresholds]) } else { (Q_INIT_TABLE2, vec![Strategy::None, Strategy::Global, Strategy::Thresholds]) };
    for s in strategies {
        let t0 = std::time::Instant::now();
        let r = servo(s, &q0, [args[0], args[1], 1.0], 60.0).unwrap();
        println!("{:?}: conv {} t {:.1} err {:.1} ({:.1},{:.1}) hit {:?} q {:?} hs {:.4}->{:.4} wall {:.2}s", s, r.converged, r.time_s, r.final_error_px, r.final_error_uv_px[0], r.final_error_uv_px[1], r.joints_at_limit, r.q_final_paper_units.map(|v| v.round()), r.h_s_start, r.h_s_end, t0.elapsed().as_secs_f64());
    }
}
