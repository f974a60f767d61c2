//! scratch
use experiments::{Sim, SimConfig};
use kinematics::twist;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn cfg(scheme: &str, cd: ([f64; 3], [f64; 3]), lim: Option<([f64; 6], [f64; 6])>) -> SimConfig {
    let mut c = SimConfig::new(scheme);
    c.plant.fixed_camera.enabled = false;
    c.task.eye_to_hand_constraints = false;
    c.task.visibility_constraints = false;
    c.task.cd_m_o = twist::pose(cd.0, cd.1);
    if let Some((lo, hi)) = lim {
        c.plant.limits.q_min = Some(lo.to_vec());
        c.plant.limits.q_max = Some(hi.to_vec());
    }
    c
}

fn run(c: SimConfig, ticks: u64) -> (experiments::Outcome, [f64; 6], f64) {
    let mut sim = Sim::new(c).unwrap();
    let mut last = [0.0; 6];
    let mut dq = 0.0;
    let o = sim.run(ticks, 0.5, |r| { last = r.q; dq = r.dq.iter().map(|x| x * x).sum::<f64>().sqrt(); });
    (o, last, dq)
}

#[test]
fn explore() {
    let q0 = [0.0, -1.2, 2.7, 0.0, 1.0, 0.0];
    let t = [-0.0794830807437925, -0.022038301666537016, 0.6851200679742381];
    let tu = [-0.2743630077558209, 0.379601128217936, -0.9269455669304485];
    let (_, qf, _) = run(cfg("classic", (t, tu), None), 20000);
    let mut lo = [0.0; 6];
    let mut hi = [0.0; 6];
    for i in 0..6 {
        let d = (qf[i] - q0[i]).abs();
        let m = 0.3 * d + 0.05;
        lo[i] = q0[i].min(qf[i]) - m;
        hi[i] = q0[i].max(qf[i]) + m;
    }
    println!("qf={qf:?}\nlo={lo:?}\nhi={hi:?}");
    for scheme in ["classic", "weighted"] {
        let mut sim = Sim::new(cfg(scheme, (t, tu), Some((lo, hi)))).unwrap();
        let o = sim.run(30000, 0.5, |r| if r.tick % 1000 == 0 {
            println!("{:6} px={:.2} en={:.4} act={} w={:.3} a={:.3} lam={:.3} |dq|={:.2e} q={:?} jld={:?}", r.tick, r.error_px, r.error_norm, r.active_constraints, r.max_weight, r.alpha, r.lambda, r.dq.iter().map(|x| x*x).sum::<f64>().sqrt(), r.q.map(|x| (x*1e3).round()/1e3), r.joint_limit_distance.map(|x| (x*1e3).round()/1e3));
        });
        println!("{scheme}: {o:?}");
    }
}
