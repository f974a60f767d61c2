//! Logging of the signals of one run into a `Table` (the run's CSV), and the
//! summary numbers scenarios read from it.
//!
//! Every signal of a `Sim` tick is logged (joints, commands, errors, ranks,
//! gain, α, every constraint weight, image points), at the decimation the
//! scenario chooses (the plant runs at 1 kHz; 100 Hz is plenty for plots).

use crate::report::Table;
use crate::sim::{Sim, StepRow};

/// Column names `<prefix>1` … `<prefix>n` (joints q1…, weights h1…).
pub fn numbered(prefix: &str, n: usize) -> impl Iterator<Item = String> + '_ {
    (1..=n).map(move |i| format!("{prefix}{i}"))
}

/// `t_s`, q1…qn, dq1…dqn: the first columns of every run's log.
pub fn joint_columns(n: usize) -> Vec<String> {
    let mut c = vec!["t_s".to_string()];
    c.extend(numbered("q", n));
    c.extend(numbered("dq", n));
    c
}

/// Column names of the standard `Sim` log for n joints, k image points and
/// w weights.
pub fn sim_columns(n: usize, k: usize, w: usize) -> Vec<String> {
    let mut c = joint_columns(n);
    for name in [
        "error_px",
        "error_norm",
        "secondary_cost",
        "task_rank",
        "projector_rank",
        "active_constraints",
        "alpha",
        "lambda",
        "max_weight",
        "fault",
        "limit_hit",
        "visible_points",
    ] {
        c.push(name.into());
    }
    c.extend(numbered("limit_distance", n));
    c.extend(numbered("h", w));
    for i in 1..=k {
        c.push(format!("u{i}"));
        c.push(format!("v{i}"));
    }
    c
}

/// Logs a `Sim` run: call `log` after every `sim.step()`.
pub struct SimLog {
    pub table: Table,
    n: usize,
    k: usize,
    w: usize,
    every: u64,
}

impl SimLog {
    /// `every`: log one tick out of `every` (and always the last one via `finish`).
    pub fn new(n: usize, k: usize, w: usize, every: u64) -> Self {
        Self {
            table: Table::new(&sim_columns(n, k, w)),
            n,
            k,
            w,
            every: every.max(1),
        }
    }

    pub fn log(&mut self, sim: &Sim, row: &StepRow) {
        if row.tick.is_multiple_of(self.every) {
            self.push(sim, row);
        }
    }

    /// Logs this row unconditionally (the last tick of a run).
    pub fn push(&mut self, sim: &Sim, row: &StepRow) {
        let t = &sim.ctl.telemetry;
        let mut v = Vec::with_capacity(self.table.columns.len());
        v.push(row.t_s);
        v.extend_from_slice(&row.q[..self.n]);
        v.extend_from_slice(&row.dq[..self.n]);
        v.extend_from_slice(&[
            row.error_px,
            row.error_norm,
            row.secondary_cost,
            row.task_rank as f64,
            row.projector_rank as f64,
            row.active_constraints as f64,
            row.alpha,
            row.lambda,
            row.max_weight,
            row.fault as f64,
            row.limit_hit as u8 as f64,
            row.visible_points as f64,
        ]);
        v.extend_from_slice(&row.joint_limit_distance[..self.n]);
        let nw = (t.n_weights as usize).min(t.weights.len());
        for i in 0..self.w {
            v.push(if i < nw { t.weights[i] } else { 0.0 });
        }
        for i in 0..self.k {
            v.push(row.points_px[i][0]);
            v.push(row.points_px[i][1]);
        }
        self.table.push(v);
    }
}

/// Largest absolute value of a column (0 when empty).
pub fn max_abs(values: &[f64]) -> f64 {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Number of sign changes of a signal, ignoring values below `dead_band`
/// in magnitude (an oscillation count).
pub fn sign_changes(values: &[f64], dead_band: f64) -> usize {
    let mut last = 0.0f64;
    let mut count = 0;
    for &v in values {
        if v.abs() <= dead_band || !v.is_finite() {
            continue;
        }
        if last != 0.0 && (v > 0.0) != (last > 0.0) {
            count += 1;
        }
        last = v;
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_changes_count_crossings_outside_the_dead_band() {
        let v = [1.0, 0.5, 0.001, -0.2, -1.0, 0.3, 0.0, 0.4];
        assert_eq!(sign_changes(&v, 0.01), 2, "+ → − → +");
        assert_eq!(max_abs(&v), 1.0, "largest magnitude");
    }
}
