//! WIP exploration
use experiments::scenarios::kermorgant2011::*;

#[test]
#[ignore]
fn explore_rotation() {
    let t0 = std::time::Instant::now();
    let r = rotation(true).unwrap();
    for run in [&r.no_avoidance, &r.one_limit, &r.two_limits] {
        println!("{}: conv {} t {:.2} err {:.2} hit {} maxw {:.5} alpha {:.2} q1 {:?} q2 {:?} last1 {:.2} last2 {:.2}", run.name, run.converged, run.time_s, run.final_error_px, run.limit_hit, run.max_weight, run.max_alpha, run.joint_extremes(0), run.joint_extremes(1), run.last_active_s(0), run.last_active_s(1));
    }
    println!("retreat {:.3} exc2 {:.5} wall {:.1}", r.retreat_m, r.joint2_excursion_m, t0.elapsed().as_secs_f64());
}

#[test]
#[ignore]
fn explore_sweep() {
    let n: usize = std::env::var("N").unwrap_or("8".into()).parse().unwrap();
    let t0 = std::time::Instant::now();
    let q0s = sweep_initial_positions(n);
    let items: Vec<(usize,[f64;6])> = q0s.into_iter().enumerate().collect();
    let runs = experiments::scenarios::sweep::parallel_map(&items, 2, false, "x", |(i,q)| {
        let mut sim = experiments::Sim::new(sweep_config(q)).unwrap();
        let o = sim.run(6000, 0.5, |_| {});
        (*i, o)
    });
    for (i, o) in &runs { println!("{i}: conv {} ticks {} err {:.2} hit {} w {:.4} a {:.2}", o.converged, o.ticks, o.final_error_px, o.limit_hit, o.max_weight, o.max_alpha); }
    println!("wall {:.1}", t0.elapsed().as_secs_f64());
}

#[test]
#[ignore]
fn explore_rotation_trace() {
    let r = rotation(true).unwrap();
    let run = &r.one_limit;
    let t = &run.trace;
    let cols = ["t_s","q1","q2","q3","q4","q5","q6","error_px","h1","alpha","dq1"];
    println!("{:?} lim {:?} {:?}", cols, run.q_min, run.q_max);
    for (k,row) in t.rows.iter().enumerate() { if k % 20 == 0 { let v: Vec<String> = cols.iter().map(|c| format!("{:.4}", row[t.index(c).unwrap()])).collect(); println!("{}", v.join(" ")); } }
}

#[test]
#[ignore]
fn explore_wall() {
    let r = experiments::scenarios::kermorgant2014::wall(true).unwrap();
    for run in [&r.minimal_x1, &r.generic_x1, &r.minimal_x2, &r.corridor_constant, &r.corridor_adaptive] {
        println!("{}: conv {} t {:.1} hmin0 {:.3} h0 {:.3} mind {:?} maxw {:.2} osc {} hend {:?} err {:.3}", run.setup.name, run.converged, run.time_s, run.h_min_start, run.h_start, run.min_distance, run.max_weight, run.oscillations, run.h_end, run.final_error_m);
    }
}
#[test]
#[ignore]
fn explore_sweep14() {
    use experiments::scenarios::kermorgant2014::*;
    let t0 = std::time::Instant::now();
    let runs = sweep(true, 2, false);
    for v in [Variant::Pbvs, Variant::Visibility, Variant::All] { println!("{:?} {:?}", v, VariantCounts::of(&runs, v)); }
    for r in &runs { println!("{:?}", r); }
    println!("wall {:.1}", t0.elapsed().as_secs_f64());
}
