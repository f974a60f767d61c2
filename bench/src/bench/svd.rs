//! `--compare-svd`: the classic law q̇ = −λ J⁺ e (Chaumette & Hutchinson
//! 2006, eq. 4–5 in joint space) computed two ways on the same inputs — the
//! daemon's `ClassicLaw` (faer SVD in a preallocated workspace, no
//! allocation) and `nalgebra_classic` below (nalgebra's `DMatrix` SVD and
//! pseudo-inverse, which allocate) — timed call by call, in this process.
//!
//! The inputs are the (joint, sensor) samples recorded during the run, turned
//! into `TickInput`s by the daemon's own `TaskBuilder`. Both laws read the
//! same λ, rcond and interaction-matrix choice, and their commands are
//! compared (`max_abs_diff_rad_s`) so the timing compares equal work.

use super::stats::{histogram, ratio, Distribution};
use anyhow::{anyhow, Result};
use daemon::controller::DIMS;
use daemon::rt::clock::now_ns;
use daemon::wire_task::WireTask;
use hdrhistogram::Histogram;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use servo::classic::{ClassicLaw, InteractionSource};
use servo::task::{TaskConfig, TaskKind};
use servo::{check_input, ControlLaw, LawError, TickInput};
use shm_types::{JointState, SensorSample};

/// Timed calls per recorded input and law.
pub const REPEATS: usize = 20;

/// The classic law's parameters, as both implementations read them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassicParams {
    pub lambda: f64,
    pub rcond: f64,
    pub source: InteractionSource,
}

impl ClassicParams {
    /// The parameters `law` holds now.
    pub fn of(law: &ClassicLaw) -> Self {
        let p = law.params();
        Self {
            lambda: p.value_of("lambda").unwrap_or(0.5),
            rcond: p.value_of("rcond").unwrap_or(1e-6),
            source: InteractionSource::from_index(
                p.index_of("interaction").map_or(0, |i| p.choice(i)),
            ),
        }
    }
}

/// q̇ = −λ J⁺ e with nalgebra: J copied into a `DMatrix` (L_s at the current
/// or desired features, or their mean), SVD, pseudo-inverse with the
/// singular values below rcond·σ_max treated as zero. The input is checked
/// finite first (nalgebra's SVD may not terminate on NaN). Returns the rank.
pub fn nalgebra_classic(
    input: &TickInput,
    params: &ClassicParams,
    dq: &mut [f64],
) -> Result<usize, LawError> {
    check_input(input, &DIMS)?;
    let t = &input.task;
    let (m, n) = (t.e.len(), input.robot.q.len());
    let j = DMatrix::from_fn(m, n, |r, c| match params.source {
        InteractionSource::Current => t.j[(r, c)],
        InteractionSource::Desired => t.j_desired[(r, c)],
        InteractionSource::Mean => 0.5 * (t.j[(r, c)] + t.j_desired[(r, c)]),
    });
    let svd = j.svd(true, true);
    let s_max = svd.singular_values.max();
    let threshold = params.rcond * s_max;
    let rank = svd
        .singular_values
        .iter()
        .filter(|&&s| s > threshold)
        .count();
    let j_pinv = svd.pseudo_inverse(threshold).map_err(|_| LawError::Svd)?;
    let dq_na = j_pinv * DVector::from_column_slice(t.e) * -params.lambda;
    dq[..n].copy_from_slice(dq_na.as_slice());
    dq[n..].fill(0.0);
    Ok(rank)
}

/// Both tick-time distributions and their ratio.
pub struct SvdComparison {
    pub faer: Histogram<u64>,
    pub nalgebra: Histogram<u64>,
    pub inputs: usize,
    pub task_rows: usize,
    pub max_abs_diff_rad_s: f64,
}

/// The JSON form of the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct SvdReport {
    /// Recorded inputs used, each timed `repeats` times per law.
    pub inputs: usize,
    pub repeats: usize,
    /// Rows of the task Jacobian (2 × points for IBVS, 6 for PBVS).
    pub task_rows: usize,
    pub faer_ns: Distribution,
    pub nalgebra_ns: Distribution,
    /// nalgebra / faer at p50 and p99 (> 1: faer is faster).
    pub ratio_nalgebra_over_faer_p50: Option<f64>,
    pub ratio_nalgebra_over_faer_p99: Option<f64>,
    /// Largest difference between the two commands, rad/s.
    pub max_abs_diff_rad_s: f64,
}

impl SvdComparison {
    pub fn report(&self) -> SvdReport {
        let (f, n) = (
            Distribution::of(&self.faer),
            Distribution::of(&self.nalgebra),
        );
        SvdReport {
            inputs: self.inputs,
            repeats: REPEATS,
            task_rows: self.task_rows,
            faer_ns: f,
            nalgebra_ns: n,
            ratio_nalgebra_over_faer_p50: ratio(n.p50_ns, f.p50_ns),
            ratio_nalgebra_over_faer_p99: ratio(n.p99_ns, f.p99_ns),
            max_abs_diff_rad_s: self.max_abs_diff_rad_s,
        }
    }
}

/// Times both laws on every recorded pair that makes a valid task.
pub fn compare(pairs: &[(JointState, SensorSample)], kind: TaskKind) -> Result<SvdComparison> {
    let mut task = WireTask::new(TaskConfig {
        kind,
        ..TaskConfig::default()
    });
    let mut law = ClassicLaw::new(DIMS);
    law.warm_up();
    let params = ClassicParams::of(&law);
    let mut out = SvdComparison {
        faer: histogram(),
        nalgebra: histogram(),
        inputs: 0,
        task_rows: 0,
        max_abs_diff_rad_s: 0.0,
    };
    let (mut dq_f, mut dq_n) = ([0.0; 6], [0.0; 6]);
    for (joint, sensor) in pairs {
        if task.build(joint, &joint.q, sensor).is_err() {
            continue;
        }
        let input = task.builder.input(0.0, 1e-3);
        let n = input.robot.q.len();
        if law.compute(&input, &mut dq_f[..n]).is_err()
            || nalgebra_classic(&input, &params, &mut dq_n[..n]).is_err()
        {
            continue;
        }
        out.inputs += 1;
        out.task_rows = input.task.e.len();
        for (a, b) in dq_f[..n].iter().zip(&dq_n[..n]) {
            out.max_abs_diff_rad_s = out.max_abs_diff_rad_s.max((a - b).abs());
        }
        for k in 0..REPEATS {
            // Alternate the order so neither law always runs on a warm cache.
            if k % 2 == 0 {
                time_faer(&mut law, &input, &mut dq_f[..n], &mut out.faer);
                time_nalgebra(&input, &params, &mut dq_n[..n], &mut out.nalgebra);
            } else {
                time_nalgebra(&input, &params, &mut dq_n[..n], &mut out.nalgebra);
                time_faer(&mut law, &input, &mut dq_f[..n], &mut out.faer);
            }
        }
    }
    if out.inputs == 0 {
        return Err(anyhow!(
            "--compare-svd: none of the {} recorded samples made a valid task (was the rig healthy?)",
            pairs.len()
        ));
    }
    Ok(out)
}

fn time_faer(law: &mut ClassicLaw, input: &TickInput, dq: &mut [f64], h: &mut Histogram<u64>) {
    let t0 = now_ns();
    let r = law.compute(input, dq);
    let t1 = now_ns();
    let _ = std::hint::black_box((r, &dq));
    h.saturating_record(t1 - t0);
}

fn time_nalgebra(
    input: &TickInput,
    params: &ClassicParams,
    dq: &mut [f64],
    h: &mut Histogram<u64>,
) {
    let t0 = now_ns();
    let r = nalgebra_classic(input, params, dq);
    let t1 = now_ns();
    let _ = std::hint::black_box((r, &dq));
    h.saturating_record(t1 - t0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_plant::{Plant, PlantConfig, Stamp};

    /// (joint, sensor) pairs from the default plant scene at a few poses.
    fn pairs() -> Vec<(JointState, SensorSample)> {
        let mut plant = Plant::new(PlantConfig::default()).expect("default plant");
        (1..=5u64)
            .map(|k| {
                let out = plant.sample(Stamp {
                    seq: k,
                    stamp_ns: k * 1_000_000,
                });
                (
                    out.joint.expect("joint sample"),
                    out.sensor.expect("sensor sample"),
                )
            })
            .collect()
    }

    #[test]
    fn nalgebra_and_faer_compute_the_same_classic_command() {
        let c = compare(&pairs(), TaskKind::Ibvs).expect("valid inputs");
        assert_eq!(c.inputs, 5, "every pair made a task");
        assert_eq!(c.task_rows, 8, "4 points → 8 features");
        assert!(
            c.max_abs_diff_rad_s < 1e-9,
            "same law, same command: Δ = {}",
            c.max_abs_diff_rad_s
        );
        assert_eq!(c.faer.len(), 5 * REPEATS as u64, "every call timed");
        assert_eq!(c.nalgebra.len(), 5 * REPEATS as u64, "every call timed");
    }

    #[test]
    fn pbvs_inputs_are_six_rows() {
        let c = compare(&pairs(), TaskKind::Pbvs).expect("valid inputs");
        assert_eq!(c.task_rows, 6, "translation + θu");
        assert!(c.max_abs_diff_rad_s < 1e-9, "Δ = {}", c.max_abs_diff_rad_s);
    }

    #[test]
    fn non_finite_input_is_refused_before_nalgebra_sees_it() {
        let (j, mut s) = pairs()[0];
        s.points[0].x = f64::NAN;
        let mut task = WireTask::new(TaskConfig::default());
        task.build(&j, &j.q, &s)
            .expect("the builder copies the NaN");
        let input = task.builder.input(0.0, 1e-3);
        let law = ClassicLaw::new(DIMS);
        let mut dq = [0.0; 6];
        assert_eq!(
            nalgebra_classic(&input, &ClassicParams::of(&law), &mut dq),
            Err(LawError::NonFinite),
            "NaN refused, not decomposed"
        );
    }

    #[test]
    fn no_valid_input_is_an_error_that_says_why() {
        let err = compare(&[], TaskKind::Ibvs).err().expect("nothing to time");
        assert!(err.to_string().contains("--compare-svd"), "{err}");
    }
}
