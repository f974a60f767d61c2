//! Randomized soak: many short lockstep servoings (plant + controller
//! in-process, `experiments::Sim`) with random initial and desired poses,
//! random schemes, tasks and gains, random scheme switches and random
//! injected plant faults. Every tick checks the safety invariants:
//!
//! - every daemon command is finite and within the joint speed limits
//!   (`Robot::dq_max`), and so is the velocity the plant applied;
//! - no joint is ever beyond its hard limit;
//! - the command is exactly zero while the daemon reports a fault, and the
//!   daemon reports a fault on every tick at which an injected plant fault
//!   is visible to it;
//! - nothing panics.
//!
//! Size: `SOAK_RUNS` runs (default 2000, about 10 s in a debug build on two
//! cores) of `SOAK_TICKS` ticks (default 200, 0.2 s of robot time). The
//! full soak (10 000 runs, about a minute) is
//! `SOAK_RUNS=10000 cargo test -p experiments --test soak -- --nocapture`.
//! A failing run prints its seed; `SOAK_SEED` replays it alone.

use experiments::{Sim, SimConfig};
use kinematics::{twist, Robot, MAX_DOF};
use servo::task::TaskKind;
use shm_types::{fault, PlantFault};
use sim_plant::{PlantConfig, TargetLayout};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Schemes drawn at random (every scheme of the registry).
const SCHEMES: [&str; 6] = shm_types::SCHEME_NAMES;

/// Relative tolerance on the speed limits (rounding of the uniform scaling).
const SPEED_TOLERANCE: f64 = 1e-9;

/// SplitMix64: a small deterministic generator, so a failing run replays
/// from its seed without any dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    fn chance(&mut self, p: f64) -> bool {
        self.uniform(0.0, 1.0) < p
    }
}

/// Totals over all runs.
#[derive(Debug, Default, Clone, Copy)]
struct Totals {
    runs: u64,
    ticks: u64,
    faults_injected: u64,
    fault_ticks: u64,
    switches: u64,
    saturated_commands: u64,
    limit_stops: u64,
    violations: u64,
    panics: u64,
    /// Ticks with each fault bit set (`fault::NAMES` order).
    by_fault: [u64; 8],
}

impl Totals {
    fn add(&mut self, o: &Totals) {
        self.runs += o.runs;
        self.ticks += o.ticks;
        self.faults_injected += o.faults_injected;
        self.fault_ticks += o.fault_ticks;
        self.switches += o.switches;
        self.saturated_commands += o.saturated_commands;
        self.limit_stops += o.limit_stops;
        self.violations += o.violations;
        self.panics += o.panics;
        for (a, b) in self.by_fault.iter_mut().zip(&o.by_fault) {
            *a += b;
        }
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A random scene: target pose at the initial q, initial q, layout, occluder.
fn random_plant(rng: &mut Rng) -> PlantConfig {
    let mut cfg = PlantConfig::default();
    cfg.target.c_t_o_m = [
        rng.uniform(-0.06, 0.06),
        rng.uniform(-0.06, 0.06),
        rng.uniform(0.5, 0.9),
    ];
    cfg.target.c_thetau_o_rad = [
        rng.uniform(-0.25, 0.25),
        rng.uniform(-0.25, 0.25),
        rng.uniform(-0.6, 0.6),
    ];
    cfg.target.layout = match rng.below(6) {
        0 => TargetLayout::Grid,
        1 => TargetLayout::Ring,
        _ => TargetLayout::Square,
    };
    cfg.occluder.enabled = rng.chance(0.15);
    let viper = kinematics::Viper850::default();
    let (q_min, q_max) = (viper.q_min(), viper.q_max());
    let mut q0 = sim_plant::config::VIPER850_Q0_RAD;
    for (i, q) in q0.iter_mut().enumerate().take(viper.dof()) {
        *q = if rng.chance(0.05) {
            // Start close to a hard limit, so that some runs run into one.
            if rng.chance(0.5) {
                q_min[i] + rng.uniform(0.0, 0.03)
            } else {
                q_max[i] - rng.uniform(0.0, 0.03)
            }
        } else {
            (*q + rng.uniform(-0.3, 0.3)).clamp(q_min[i] + 1e-3, q_max[i] - 1e-3)
        };
    }
    cfg.q0 = Some(q0[..viper.dof()].to_vec());
    cfg
}

/// A random run: scheme, task, gain, desired pose.
fn random_sim(rng: &mut Rng) -> anyhow::Result<Sim> {
    let scheme = SCHEMES[rng.below(SCHEMES.len())];
    let lambda = if rng.chance(0.2) {
        rng.uniform(5.0, 10.0)
    } else {
        rng.uniform(0.2, 3.0)
    };
    let mut cfg = SimConfig::new(scheme);
    if scheme != "hold" {
        cfg = cfg.param("lambda", lambda);
    }
    cfg.plant = random_plant(rng);
    cfg.blend_s = if rng.chance(0.5) { 0.0 } else { 0.05 };
    cfg.task.kind = if rng.chance(0.25) {
        TaskKind::Pbvs
    } else {
        TaskKind::Ibvs
    };
    cfg.task.cd_m_o = twist::pose(
        [
            rng.uniform(-0.08, 0.08),
            rng.uniform(-0.08, 0.08),
            rng.uniform(0.35, 0.8),
        ],
        [
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.6, 0.6),
        ],
    );
    Sim::new(cfg)
}

/// Whether the daemon can see this plant fault in the sample it gets.
/// A PBVS task reads the pose measurement, not the points, so hidden
/// points are not a fault for it.
fn visible_to_daemon(bits: u32, kind: TaskKind) -> bool {
    let hidden = 1 << PlantFault::PointsHidden.code();
    match kind {
        TaskKind::Ibvs => bits != 0,
        TaskKind::Pbvs => bits & !hidden != 0,
    }
}

/// One run; returns its totals. Every violated invariant is printed with
/// the seed and counted.
fn soak_run(seed: u64, ticks: u64) -> Totals {
    let mut t = Totals {
        runs: 1,
        ..Totals::default()
    };
    let mut rng = Rng(seed);
    let mut sim = match random_sim(&mut rng) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("seed {seed}: cannot build the run: {e}");
            t.violations += 1;
            return t;
        }
    };
    let kind = sim.ctl.builder().config.kind;
    let limits = *sim.plant.limits();
    let dq_max = limits.dq_max;
    let n = limits.dof;
    let fault_at: Vec<(u64, PlantFault, f64)> = (0..rng.below(3))
        .map(|_| {
            let f = PlantFault::ALL[rng.below(PlantFault::ALL.len())];
            (
                rng.below(ticks as usize) as u64,
                f,
                rng.uniform(0.001, 0.08),
            )
        })
        .collect();
    let switch_at = rng.chance(0.3).then(|| rng.below(ticks as usize) as u64);
    let switch_to = SCHEMES[rng.below(SCHEMES.len())];
    let violation = |t: &mut Totals, tick: u64, what: String| {
        if t.violations < 5 {
            eprintln!("seed {seed} tick {tick}: {what}");
        }
        t.violations += 1;
    };
    let was_at_limit = |q: &[f64; MAX_DOF]| {
        (0..n)
            .filter(|&i| q[i] <= limits.q_min[i] || q[i] >= limits.q_max[i])
            .count()
    };
    let mut at_limit = was_at_limit(&sim.plant.q());
    for k in 0..ticks {
        for &(at, f, d) in &fault_at {
            if at == k {
                sim.plant
                    .inject_fault(f, d)
                    .expect("a finite positive duration is accepted");
                t.faults_injected += 1;
            }
        }
        if switch_at == Some(k) {
            if let Err(e) = sim.switch(switch_to) {
                violation(&mut t, k, format!("switch to {switch_to} refused: {e}"));
            }
            t.switches += 1;
        }
        let plant_faults = sim.plant.active_faults();
        let row = sim.step();
        t.ticks += 1;
        let dq = row.dq;
        if !dq.iter().all(|v| v.is_finite()) {
            violation(&mut t, k, format!("non-finite command {dq:?}"));
        }
        for i in 0..MAX_DOF {
            let max = if i < n { dq_max[i] } else { 0.0 };
            if dq[i].abs() > max * (1.0 + SPEED_TOLERANCE) {
                violation(
                    &mut t,
                    k,
                    format!("command joint {i}: {} beyond {max} rad/s", dq[i]),
                );
            }
            let applied = sim.plant.dq()[i];
            if applied.abs() > max * (1.0 + SPEED_TOLERANCE) {
                violation(
                    &mut t,
                    k,
                    format!("applied joint {i}: {applied} beyond {max} rad/s"),
                );
            }
        }
        if (0..n).any(|i| (dq[i].abs() - dq_max[i]).abs() <= dq_max[i] * 1e-6) {
            t.saturated_commands += 1;
        }
        let q = sim.plant.q();
        for (i, qi) in q.iter().enumerate().take(n) {
            if !(limits.q_min[i] <= *qi && *qi <= limits.q_max[i]) {
                violation(
                    &mut t,
                    k,
                    format!(
                        "joint {i} at {qi} beyond [{}, {}]",
                        limits.q_min[i], limits.q_max[i]
                    ),
                );
            }
        }
        let now_at_limit = was_at_limit(&q);
        t.limit_stops += now_at_limit.saturating_sub(at_limit) as u64;
        at_limit = now_at_limit;
        if row.fault != 0 {
            t.fault_ticks += 1;
            for (count, (bit, _)) in t.by_fault.iter_mut().zip(fault::NAMES) {
                *count += (row.fault & bit != 0) as u64;
            }
            if dq.iter().any(|v| *v != 0.0) {
                violation(
                    &mut t,
                    k,
                    format!("fault {} but command {dq:?}", fault::describe(row.fault)),
                );
            }
        }
        if visible_to_daemon(plant_faults, kind) && row.fault == 0 {
            violation(
                &mut t,
                k,
                format!("plant fault bits {plant_faults:#b} active but the daemon saw no fault"),
            );
        }
    }
    t
}

/// Runs one seed, turning a panic into a counted violation.
fn guarded_run(seed: u64, ticks: u64) -> Totals {
    match catch_unwind(AssertUnwindSafe(|| soak_run(seed, ticks))) {
        Ok(t) => t,
        Err(_) => {
            eprintln!("seed {seed}: panicked");
            Totals {
                runs: 1,
                panics: 1,
                violations: 1,
                ..Totals::default()
            }
        }
    }
}

#[test]
fn random_servoings_with_random_faults_never_break_the_safety_invariants() {
    let runs = env_u64("SOAK_RUNS", 2000);
    let ticks = env_u64("SOAK_TICKS", 200);
    let base = env_u64("SOAK_BASE_SEED", 0x5eed_0000);
    let seeds: Vec<u64> = match std::env::var("SOAK_SEED").ok().and_then(|s| s.parse().ok()) {
        Some(seed) => vec![seed],
        None => (0..runs).map(|i| base + i).collect(),
    };
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(2)
        .min(seeds.len().max(1));
    let start = std::time::Instant::now();
    let mut totals = Totals::default();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|w| {
                let seeds = &seeds;
                s.spawn(move || {
                    let mut t = Totals::default();
                    for seed in seeds.iter().skip(w).step_by(threads) {
                        t.add(&guarded_run(*seed, ticks));
                    }
                    t
                })
            })
            .collect();
        for h in handles {
            totals.add(&h.join().expect("a soak worker thread died"));
        }
    });
    println!(
        "soak: {} runs, {} ticks, {} faults injected, {} fault ticks, {} switches, \
         {} saturated commands, {} joint limit stops, {} panics, violations = {} ({:.1} s, {} threads)",
        totals.runs,
        totals.ticks,
        totals.faults_injected,
        totals.fault_ticks,
        totals.switches,
        totals.saturated_commands,
        totals.limit_stops,
        totals.panics,
        totals.violations,
        start.elapsed().as_secs_f64(),
        threads,
    );
    let by_fault: Vec<String> = fault::NAMES
        .iter()
        .zip(totals.by_fault)
        .map(|((_, name), n)| format!("{name} {n}"))
        .collect();
    println!("soak: fault ticks by kind: {}", by_fault.join(", "));
    assert_eq!(
        totals.runs,
        seeds.len() as u64,
        "every run must be accounted for"
    );
    assert!(
        totals.faults_injected > 0 || seeds.len() < 10,
        "the soak must inject faults"
    );
    assert_eq!(
        totals.violations, 0,
        "safety invariants violated (seeds printed above; replay one with SOAK_SEED)"
    );
}
