//! Mansard & Chaumette 2005: directional redundancy (`directional`): the
//! secondary command may use every direction of the SVD basis of J along
//! which it does not increase the main-task error (eq. 9–23).
//!
//! - `full-rank` (§V-A, Fig. 2–3): the Viper s850, 4-point IBVS (8 features,
//!   rank 6: every DOF constrained). One joint's limit is narrowed so that
//!   the free IBVS path crosses it while both ends are inside (the articular
//!   domain is not convex along the path). `gpm` (thresholds cost) has a
//!   null projector and ends in the limit; `directional` (joint-limit cost)
//!   frees DOF while the error is not zero and avoids it.
//! - `occlusion` (§V-B, Fig. 5–7): a 4-DOF main task — 2-point IBVS, whose 4
//!   features fix the centre, the size (distance) and the orientation about
//!   the optical axis of the segment — while a sphere crosses between the
//!   camera and the target. No avoidance, the classical projector I − J⁺J
//!   and the directional projector P_z, both with the same occlusion force z
//!   (eq. 27, 30–31). The scenario drives the daemon's task builder and the
//!   `directional` law itself, to apply the classical projector to the
//!   same z (the law offers only P_z).

use super::kermorgant2011::{run_sim, write_traces, SimRun};
use super::rig::Rig;
use super::setup::{converged_text, ibvs_task, RunOptions};
use super::trace::joint_columns;
use crate::figures::{save_into, Panel, Series};
use crate::report::{fmt, Comparison, Report, Table, Verdict};
use crate::sim::SimConfig;
use daemon::controller::DIMS;
use daemon::wire_task::WireTask;
use faer::Mat;
use kinematics::{twist, Robot, Viper850, MAX_DOF};
use servo::directional::DirectionalLaw;
use servo::linalg::Svd;
use servo::ControlLaw;
use sim_plant::{PlantConfig, TargetLayout};

pub const FULL_RANK: &str = "mansard2005-full-rank";
pub const OCCLUSION: &str = "mansard2005-occlusion";

/// Gain λ of both experiments, 1/s.
pub const LAMBDA: f64 = 0.5;
/// Gain of the joint-limit force of `directional` (eq. 27), rad/s.
pub const K_JOINT: f64 = 5.0;
/// Margin of the narrowed joint's other limit beyond its path, rad.
pub const OTHER_SIDE_RAD: f64 = 0.3;
/// Convergence: RMS image error, px.
pub const CONVERGED_PX: f64 = 0.5;

/// The full-rank scene: the default Viper scene with a larger displacement
/// (the target turned by 60° about the optical axis and shifted).
fn full_rank_config(scheme: &str, q_min: [f64; MAX_DOF], q_max: [f64; MAX_DOF]) -> SimConfig {
    let mut plant = PlantConfig::default();
    plant.fixed_camera.enabled = false;
    plant.target.c_t_o_m = [0.08, -0.05, 0.7];
    plant.target.c_thetau_o_rad = [0.2, -0.2, 1.0];
    plant.limits.q_min = Some(q_min[..6].to_vec()); // 6-joint robots
    plant.limits.q_max = Some(q_max[..6].to_vec()); // 6-joint robots
    let task = ibvs_task(Viper850::e_m_c_default(), 0.5);
    let mut cfg = SimConfig::new(scheme).param("lambda", LAMBDA);
    cfg = match scheme {
        "gpm" => cfg.choice("cost", "thresholds"),
        "directional" => cfg.choice("cost", "joint_limits").param("k_joint", K_JOINT),
        _ => cfg,
    };
    cfg.plant = plant;
    cfg.task = task;
    cfg
}

/// The runs of §V-A and the narrowed joint.
#[derive(Debug, Clone)]
pub struct FullRankRuns {
    pub free: SimRun,
    pub gpm: SimRun,
    pub directional: SimRun,
    /// Narrowed joint (0-based) and its new limit.
    pub joint: usize,
    pub limit: f64,
    pub upper: bool,
}

/// The arm joint (1–3, the paper plots q1, q2) whose free path leaves the
/// interval of its two ends by the largest fraction of its range: (joint,
/// overshoot, is it above).
fn most_overshooting(run: &SimRun) -> (usize, f64, bool) {
    let mut best = (0, 0.0, true);
    for i in 0..3 {
        let q = run.trace.column(&format!("q{}", i + 1));
        let (Some(first), Some(last)) = (q.first(), q.last()) else {
            continue;
        };
        let (lo, hi) = run.joint_extremes(i);
        let range = run.q_max[i] - run.q_min[i];
        let over_hi = (hi - first.max(*last)) / range;
        let over_lo = (first.min(*last) - lo) / range;
        if over_hi > best.1 {
            best = (i, over_hi, true);
        }
        if over_lo > best.1 {
            best = (i, over_lo, false);
        }
    }
    best
}

pub fn full_rank(quick: bool) -> anyhow::Result<FullRankRuns> {
    let _ = quick;
    let max_t = 40.0;
    let viper = Viper850::default();
    let (lo, hi) = (viper.q_min, viper.q_max);
    // Each run: to convergence or 40 s, logged every 10 ticks (100 Hz).
    let run = |name: &str, scheme: &str, lo, hi| {
        run_sim(
            name,
            full_rank_config(scheme, lo, hi),
            max_t,
            CONVERGED_PX,
            10,
        )
    };
    let free = run("free", "classic", lo, hi)?;
    let (joint, _, upper) = most_overshooting(&free);
    let q = free.trace.column(&format!("q{}", joint + 1));
    let (a, b) = (q[0], q[q.len() - 1]);
    let (ext_lo, ext_hi) = free.joint_extremes(joint);
    // The new limit halfway between the end point and the free extreme.
    let (mut lo1, mut hi1) = (lo, hi);
    // The other limit 0.3 rad beyond the other end, so that the joint's
    // range (and its activation band, ρ of it) is of the size of the motion.
    let limit = if upper {
        let l = 0.5 * (a.max(b) + ext_hi);
        hi1[joint] = l;
        lo1[joint] = a.min(b).min(ext_lo) - OTHER_SIDE_RAD;
        l
    } else {
        let l = 0.5 * (a.min(b) + ext_lo);
        lo1[joint] = l;
        hi1[joint] = a.max(b).max(ext_hi) + OTHER_SIDE_RAD;
        l
    };
    let gpm = run("gpm", "gpm", lo1, hi1)?;
    let directional = run("directional", "directional", lo1, hi1)?;
    Ok(FullRankRuns {
        free,
        gpm,
        directional,
        joint,
        limit,
        upper,
    })
}

pub(crate) fn full_rank_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = full_rank(opts.quick)?;
    r.setup.push(
        "robot: Viper s850 (kinematics::Viper850), its eye-in-hand camera; plant at 1 kHz".into(),
    );
    r.setup.push(format!(
        "task: 4-point IBVS (8 features, rank 6), target 0.7 m ahead turned by ≈ 60° about the optical axis, desired pose 0.5 m ahead; λ = {LAMBDA} 1/s; converged below {CONVERGED_PX} px"
    ));
    r.setup.push(format!(
        "joint {} narrowed: its {} limit set halfway between the free IBVS path's extreme and the end points, at {:.3} rad (both ends inside, the path crosses it)",
        runs.joint + 1,
        if runs.upper { "upper" } else { "lower" },
        runs.limit
    ));
    r.setup.push(format!(
        "gpm: thresholds cost (ρ = 0.1, β = 0.4); directional: joint-limit cost (eq. 29, ρ = 0.1), k_joint = {K_JOINT} rad/s, horizon T = 0.5 s; the paper's features are image moments, here image points"
    ));
    // free.csv, gpm.csv, directional.csv
    write_traces(
        r,
        &opts.out_dir,
        &[&runs.free, &runs.gpm, &runs.directional],
    )?;
    let g = &runs.gpm;
    let d = &runs.directional;
    r.compare(Comparison::new(
        "classical redundancy (gpm): projector rank",
        "0 (full-rank task)",
        format!("max {}", max_col(&g.trace, "projector_rank")),
        Verdict::reproduced_if(max_col(&g.trace, "projector_rank") == 0.0),
        "",
    ));
    r.compare(Comparison::new(
        "gpm ends in the joint limit, servo fails",
        "yes",
        format!(
            "limit {}, {} (final error {:.1} px)",
            if g.limit_hit {
                "reached"
            } else {
                "not reached"
            },
            converged_text(g.converged),
            g.final_error_px
        ),
        Verdict::graded(g.limit_hit && !g.converged, g.limit_hit),
        "",
    ));
    r.compare(Comparison::new(
        "directional: limit avoided, task completed",
        "yes",
        format!(
            "limit {}, {} in {:.1} s",
            if d.limit_hit { "reached" } else { "avoided" },
            converged_text(d.converged),
            d.time_s
        ),
        Verdict::reproduced_if(!d.limit_hit && d.converged),
        "",
    ));
    let pr = max_col(&d.trace, "projector_rank");
    r.compare(Comparison::new(
        "directional: rank of P_z while the error is not zero",
        "> 0 near the limit (Fig. 3)",
        format!("max {pr:.0}, 0 at the end"),
        Verdict::reproduced_if(pr > 0.0),
        "",
    ));
    let j = runs.joint;
    let panel_q = |run: &SimRun, c: usize| {
        Series::new(
            run.name.as_str(),
            run.trace.column(&format!("q{}", j + 1 - (j > 0) as usize)),
            run.trace.column(&format!("q{}", j + 1)),
        )
        .color(c)
    };
    let other = if j > 0 { j } else { 1 };
    let mut a = Panel::new(
        &format!("(a) articular trajectory: q{} vs q{}", j + 1, other),
        &format!("q{other} (rad)"),
        &format!("q{} (rad)", j + 1),
    )
    .with(panel_q(&runs.free, 6).dashed())
    .with(panel_q(&runs.gpm, 2))
    .with(panel_q(&runs.directional, 1))
    .hline(runs.limit);
    a.legend = true;
    let b = Panel::new("(b) rank of the projector", "t (s)", "rank")
        .with(Series::over_time("directional P_z", &d.trace, "projector_rank").color(1))
        .with(
            Series::over_time("gpm I − J⁺J", &g.trace, "projector_rank")
                .color(2)
                .dashed(),
        )
        .y_range(-0.2, 6.2);
    let c = Panel::new("(c) image error", "t (s)", "px")
        .with(Series::over_time("gpm", &g.trace, "error_px").color(2))
        .with(Series::over_time("directional", &d.trace, "error_px").color(1));
    save_into(
        r,
        &opts.out_dir,
        "full_rank.png",
        "Fig. 2–3: (a) articular trajectory (free IBVS dashed, gpm green ends in the limit, directional blue), the narrowed limit dotted; (b) rank of the projector; (c) image error",
        &[a, b, c],
        3,
    )?;
    Ok(())
}

fn max_col(t: &Table, name: &str) -> f64 {
    t.column(name).iter().fold(0.0f64, |m, v| m.max(*v))
}

// ------------------------------------------------------------ occlusion ---

/// Which projector the occlusion force goes through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projector {
    /// No avoidance: dq = J⁺ de.
    None,
    /// Classical redundancy: dq = J⁺ de + (I − J⁺J) z (eq. 7).
    Classical,
    /// Directional redundancy: dq = J⁺ de + P_z z (eq. 23).
    Directional,
}

impl Projector {
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Classical => "classical",
            Self::Directional => "directional",
        }
    }
}

/// One occlusion run.
#[derive(Debug, Clone)]
pub struct OcclusionRun {
    pub projector: Projector,
    /// Occluder period (start → end → start), s.
    pub occluder_period_s: f64,
    /// A target point was hidden at some tick (the servo then fails).
    pub occluded: bool,
    pub occluded_at_s: f64,
    pub converged: bool,
    pub time_s: f64,
    /// Smallest image distance between the occluder and a target point, px.
    pub min_clearance_px: f64,
    pub trace: Table,
}

/// Occluder gain and sharpness of eq. 30–31.
pub const K_OCCLUSION: f64 = 0.5;
pub const BETA_OCCLUSION: f64 = 50.0;

fn occlusion_plant(period_s: f64) -> PlantConfig {
    let mut plant = PlantConfig::default();
    plant.fixed_camera.enabled = false;
    // Two points 0.2 m apart: the segment's centre, length and orientation
    // make the 4-DOF task.
    plant.target.layout = TargetLayout::Ring;
    plant.target.n_points = 2;
    plant.target.size_m = 0.2;
    plant.target.c_t_o_m = [0.03, 0.02, 0.65];
    plant.target.c_thetau_o_rad = [0.1, -0.1, 0.35];
    // A 4 cm sphere 0.25 m in front of the target, crossing from the left
    // towards the target's line of sight once per half period.
    plant.occluder.enabled = true;
    plant.occluder.radius_m = 0.04;
    plant.occluder.o_p_start_m = [-0.35, 0.0, -0.25];
    plant.occluder.o_p_end_m = Some([0.35, 0.0, -0.25]);
    plant.occluder.period_s = period_s;
    plant
}

/// One servoing with the occluder moving at `period_s`.
pub fn occlusion_run(
    projector: Projector,
    period_s: f64,
    max_time_s: f64,
) -> anyhow::Result<OcclusionRun> {
    let mut rig = Rig::new(occlusion_plant(period_s))?;
    let mut task = WireTask::new(ibvs_task(Viper850::e_m_c_default(), 0.55));
    let mut law = DirectionalLaw::new(DIMS);
    {
        let p = law.params_mut();
        let err = |e| anyhow::anyhow!("directional: {e:?}");
        p.set("lambda", LAMBDA).map_err(err)?;
        p.set_choice("cost", "occlusion").map_err(err)?;
        p.set("k_occlusion", K_OCCLUSION).map_err(err)?;
        p.set("beta", BETA_OCCLUSION).map_err(err)?;
    }
    let mut svd = Svd::new(DIMS.max_task, MAX_DOF);
    let mut proj = Mat::<f64>::zeros(MAX_DOF, MAX_DOF);
    let mut cols = joint_columns(6);
    cols.extend(
        [
            "error_px",
            "clearance_px",
            "vz_primary",
            "vz_secondary",
            "projector_rank",
            "u1",
            "v1",
            "u2",
            "v2",
            "u_occ",
            "v_occ",
        ]
        .map(String::from),
    );
    let mut trace = Table::new(&cols);
    let mut run = OcclusionRun {
        projector,
        occluder_period_s: period_s,
        occluded: false,
        occluded_at_s: f64::NAN,
        converged: false,
        time_s: 0.0,
        min_clearance_px: f64::INFINITY,
        trace: Table::default(),
    };
    let e_m_c = Viper850::e_m_c_default();
    let c_v_e = twist::velocity_twist(&e_m_c.inverse());
    let viper = Viper850::default();
    let ticks = (max_time_s / rig.plant.period_s()).round() as u64;
    let mut below = 0;
    for tick in 0..ticks {
        let (joint, sensor) = rig.observe();
        let occ = sensor.occluder;
        let clearance = sensor
            .points()
            .iter()
            .map(|p| (p.u_px - occ.centre.u_px).hypot(p.v_px - occ.centre.v_px))
            .fold(f64::INFINITY, f64::min);
        run.min_clearance_px = run.min_clearance_px.min(clearance);
        if sensor.visible_points() < sensor.n_points as usize {
            run.occluded = true;
            run.occluded_at_s = rig.time_s();
            break;
        }
        if task.build(&joint, &joint.q, &sensor).is_err() {
            break;
        }
        let n = task.builder.dof();
        let input = task.builder.input(rig.time_s(), rig.plant.period_s());
        let mut dq = [0.0; MAX_DOF];
        let report = law
            .compute(&input, &mut dq[..n])
            .map_err(|e| anyhow::anyhow!("directional: {e}"))?;
        let terms = law.terms();
        let mut secondary = [0.0; MAX_DOF];
        let mut rank = report.projector_rank as f64;
        match projector {
            Projector::None => {
                dq[..n].copy_from_slice(terms.primary);
                rank = 0.0;
            }
            Projector::Classical => {
                svd.decompose(input.task.j)
                    .map_err(|_| anyhow::anyhow!("SVD"))?;
                let r = svd.null_projector_into(1e-6, proj.as_mut().submatrix_mut(0, 0, n, n));
                for i in 0..n {
                    secondary[i] = (0..n).map(|k| proj[(i, k)] * terms.z[k]).sum();
                    dq[i] = terms.primary[i] + secondary[i];
                }
                rank = (n - r) as f64;
            }
            Projector::Directional => secondary[..n].copy_from_slice(terms.secondary),
        }
        let mut q = [0.0; MAX_DOF];
        q[..n].copy_from_slice(&joint.q[..n]);
        let c_j = c_v_e * viper.e_j_e(&q);
        let vz = |v: &[f64]| (0..n).map(|k| c_j[(2, k)] * v[k]).sum::<f64>();
        let err = task.builder.error_px;
        if tick % 10 == 0 {
            let mut row = vec![rig.time_s()];
            row.extend_from_slice(&joint.q[..6]);
            row.extend_from_slice(&dq[..6]);
            row.extend_from_slice(&[err, clearance, vz(terms.primary), vz(&secondary), rank]);
            for p in sensor.points() {
                row.extend_from_slice(&[p.u_px, p.v_px]);
            }
            row.extend_from_slice(&[occ.centre.u_px, occ.centre.v_px]);
            trace.push(row);
        }
        below = if err < CONVERGED_PX { below + 1 } else { 0 };
        if below >= 50 {
            run.converged = true;
            break;
        }
        rig.apply(&dq[..n]);
    }
    run.time_s = rig.time_s();
    run.trace = trace;
    Ok(run)
}

/// Occluder periods of the full scenario (slow → fast crossing), s.
pub const OCCLUDER_PERIODS_S: [f64; 6] = [20.0, 10.0, 8.0, 7.0, 6.0, 4.0];
/// The period of the figures and of the quick form, s.
pub const OCCLUDER_PERIOD_S: f64 = 7.0;

/// Every run: the three projectors at each occluder period.
pub fn occlusion(quick: bool) -> anyhow::Result<Vec<OcclusionRun>> {
    let periods: &[f64] = if quick {
        &[OCCLUDER_PERIOD_S]
    } else {
        &OCCLUDER_PERIODS_S
    };
    let mut out = Vec::new();
    for &p in periods {
        for proj in [
            Projector::None,
            Projector::Classical,
            Projector::Directional,
        ] {
            out.push(occlusion_run(proj, p, 30.0)?);
        }
    }
    Ok(out)
}

pub(crate) fn occlusion_scenario(opts: &RunOptions, r: &mut Report) -> anyhow::Result<()> {
    let runs = occlusion(opts.quick)?;
    r.setup.push("robot: Viper s850 and its eye-in-hand camera in the plant at 1 kHz; the scenario drives the daemon's task builder and the `directional` law (to apply the classical projector to the same z)".into());
    r.setup.push("main task: IBVS of 2 points 0.2 m apart — 4 features, rank 4: the segment's centre (2), length (distance) and orientation (rotation about the optical axis) — the paper's 4-DOF task with moments; desired: 0.55 m ahead".into());
    r.setup.push(format!(
        "occluder: a 4 cm sphere 0.25 m in front of the target moving on a 0.7 m segment across the line of sight, back and forth with the period listed; occlusion force z = −k (∂d/∂q)⁺ ∇V, V = e^(−β d²), β = {BETA_OCCLUSION}, k = {K_OCCLUSION}; λ = {LAMBDA} 1/s, horizon T = 0.5 s"
    ));
    r.setup.push("a hidden target point ends the run as a failure (the paper's servo fails when the target is occluded)".into());
    for run in &runs {
        r.write_csv(
            &opts.out_dir,
            &format!("{}_{:.0}s.csv", run.projector.name(), run.occluder_period_s),
            &run.trace,
        )?;
    }
    let find = |p: Projector, period: f64| {
        runs.iter()
            .find(|x| x.projector == p && x.occluder_period_s == period)
    };
    let outcome = |x: &OcclusionRun| {
        if x.occluded {
            format!("occluded at {:.1} s", x.occluded_at_s)
        } else if x.converged {
            format!(
                "avoided, converged in {:.1} s (clearance ≥ {:.0} px)",
                x.time_s, x.min_clearance_px
            )
        } else {
            format!("avoided, not converged in {:.0} s", x.time_s)
        }
    };
    for (p, paper) in [
        (Projector::None, "occluded, servo fails"),
        (Projector::Classical, "not fast enough: occluded"),
        (Projector::Directional, "occlusion avoided"),
    ] {
        let Some(x) = find(p, OCCLUDER_PERIOD_S) else {
            continue;
        };
        let ok = match p {
            Projector::Directional => !x.occluded,
            _ => x.occluded,
        };
        r.compare(Comparison::new(
            format!("{}, occluder period {OCCLUDER_PERIOD_S:.0} s", p.name()),
            paper,
            outcome(x),
            Verdict::reproduced_if(ok),
            if p == Projector::Classical && !ok {
                "with this occluder speed the 2 free DOF suffice; the speed at which the classical projector fails is in the rows below"
            } else {
                ""
            },
        ));
    }
    if !opts.quick {
        for &period in &OCCLUDER_PERIODS_S {
            let line = [
                Projector::None,
                Projector::Classical,
                Projector::Directional,
            ]
            .iter()
            .filter_map(|&p| {
                find(p, period).map(|x| {
                    format!(
                        "{}: {}",
                        p.name(),
                        if x.occluded { "occluded" } else { "avoided" }
                    )
                })
            })
            .collect::<Vec<_>>()
            .join("; ");
            r.compare(Comparison::new(
                format!("occluder period {period:.0} s"),
                "directional avoids where classical fails",
                line,
                Verdict::NoPaperValue,
                "",
            ));
        }
    }
    let (Some(c), Some(d)) = (
        find(Projector::Classical, OCCLUDER_PERIOD_S),
        find(Projector::Directional, OCCLUDER_PERIOD_S),
    ) else {
        return Ok(());
    };
    let vz_c = c.trace.column("vz_secondary");
    let vz_d = d.trace.column("vz_secondary");
    let mx = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    r.compare(Comparison::new(
        "motion along the optical axis in the avoidance term",
        "null with the classical projector, not with the directional one (Fig. 5)",
        format!(
            "max |v_z| classical {}, directional {} m/s",
            fmt(mx(&vz_c), 4),
            fmt(mx(&vz_d), 4)
        ),
        Verdict::reproduced_if(mx(&vz_d) > mx(&vz_c)),
        "v_z of the secondary term in the camera frame",
    ));
    // The classical projector (green) beside the directional one (blue).
    let versus = |title: &str, unit: &str, column: &str| {
        Panel::new(title, "t (s)", unit)
            .with(Series::over_time("classical", &c.trace, column).color(2))
            .with(Series::over_time("directional", &d.trace, column).color(1))
    };
    let a = versus(
        "(a) optical-axis velocity of the avoidance term",
        "m/s",
        "vz_secondary",
    );
    let b = versus(
        "(b) clearance occluder – target points",
        "px",
        "clearance_px",
    );
    let e = versus("(c) image error", "px", "error_px");
    save_into(
        r,
        &opts.out_dir,
        "occlusion.png",
        "Fig. 5–7: (a) v_z of the avoidance term, (b) image distance between the occluder and the nearest target point, (c) image error; classical projector (green) and directional (blue)",
        &[a, b, e],
        3,
    )?;
    Ok(())
}
