//! scratch
use experiments::{Sim, SimConfig};

fn run(scheme: &str, q_min: [f64; 6], q_max: [f64; 6], params: &[(&str, f64)]) {
    let mut cfg = SimConfig::new(scheme);
    for (n, v) in params {
        cfg = cfg.param(n, *v);
    }
    cfg.plant.limits.q_min = Some(q_min.to_vec());
    cfg.plant.limits.q_max = Some(q_max.to_vec());
    let mut sim = Sim::new(cfg).unwrap();
    let mut rows = Vec::new();
    let t0=std::time::Instant::now(); let o = sim.run(30000, 0.5, |r| rows.push(*r)); println!("{:?} alpha={} w={}", t0.elapsed(), o.max_alpha, o.max_weight);
    let mut mind = [1.0f64; 6];
    for r in &rows {
        for i in 0..6 {
            mind[i] = mind[i].min(r.joint_limit_distance[i]);
        }
    }
    println!(
        "{scheme} {params:?}: conv={} ticks={} e={:.3} hit={} mind={:?}",
        o.converged,
        o.ticks,
        o.final_error_px,
        o.limit_hit,
        mind.map(|x| (x * 1000.0).round() / 1000.0)
    );
    for r in rows.iter().step_by(1000) {
        println!(
            "{:6} e={:8.3} rank={} free={} c={:.4} q={:?}",
            r.tick,
            r.error_px,
            r.task_rank,
            r.projector_rank,
            r.secondary_cost,
            r.q.map(|x| (x * 1000.0).round() / 1000.0)
        );
    }
}

#[test]
fn explore() {
    let q_min = [-0.4, -1.22, 2.5, -0.3, 0.2, -0.3];
    let q_max = [0.3, -0.9, 3.4, 0.6, 1.2, 0.3];
    run("fusion", q_min, q_max, &[]);
    run("weighted", q_min, q_max, &[]);
}
