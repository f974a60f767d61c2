//! What a benchmark starts `servod` and `viper-sim` with (the children
//! themselves are `client::children::Children`): the pass-through real-time
//! options, the plant's target chosen by `--points`, the grace time before
//! SIGKILL, and the plant's run report (`viper-sim --latency-out`) read back
//! when it stops.

use anyhow::{anyhow, Context, Result};
use sim_plant::run::{PlantRunReport, RUN_REPORT_FORMAT};
use sim_plant::{PlantConfig, TargetLayout};
use std::path::Path;
use std::time::Duration;

/// How long a child gets between SIGTERM and SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

/// Real-time options passed to both processes (and used by the bare loop).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtArgs {
    pub priority: Option<i32>,
    pub cpu: Option<usize>,
    pub lock_memory: bool,
    pub spin_us: Option<u64>,
}

impl RtArgs {
    /// The flags, as both `servod` and `viper-sim` spell them.
    pub fn flags(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(p) = self.priority {
            v.extend(["--rt-priority".to_string(), p.to_string()]);
        }
        if let Some(c) = self.cpu {
            v.extend(["--cpu".to_string(), c.to_string()]);
        }
        if self.lock_memory {
            v.push("--lock-memory".to_string());
        }
        if let Some(s) = self.spin_us {
            v.extend(["--spin-us".to_string(), s.to_string()]);
        }
        v
    }
}

/// The plant's scene for `--points N`: the default square for 4 (or none),
/// a rows × cols grid when N factors with both sides ≥ 2 (the squarest
/// one), a ring of N points otherwise.
pub fn plant_config(points: Option<usize>) -> PlantConfig {
    let mut cfg = PlantConfig::default();
    let Some(n) = points else {
        return cfg;
    };
    if n == 4 {
        cfg.target.layout = TargetLayout::Square;
        return cfg;
    }
    let rows = (2..=n)
        .take_while(|r| r * r <= n)
        .filter(|r| n % r == 0)
        .last();
    match rows {
        Some(rows) => {
            cfg.target.layout = TargetLayout::Grid;
            cfg.target.rows = rows;
            cfg.target.cols = n / rows;
        }
        None => {
            cfg.target.layout = TargetLayout::Ring;
            cfg.target.n_points = n;
        }
    }
    cfg
}

/// Reads the report `viper-sim --latency-out` wrote.
pub fn read_plant_report(path: &Path) -> Result<PlantRunReport> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("viper-sim wrote no run report at {}", path.display()))?;
    let report: PlantRunReport = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a viper-sim run report", path.display()))?;
    if report.format != RUN_REPORT_FORMAT {
        return Err(anyhow!(
            "{}: format {:?}, expected {RUN_REPORT_FORMAT:?} (rebuild viper-sim and servoctl together)",
            path.display(),
            report.format
        ));
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_choose_the_square_a_grid_or_a_ring() {
        assert_eq!(plant_config(None), PlantConfig::default(), "default scene");
        assert_eq!(plant_config(Some(4)).target.point_count(), 4, "square");
        let g = plant_config(Some(12)).target;
        assert_eq!(
            (g.layout, g.rows, g.cols),
            (TargetLayout::Grid, 3, 4),
            "12 = 3 × 4, the squarest grid"
        );
        let r = plant_config(Some(7)).target;
        assert_eq!(
            (r.layout, r.point_count()),
            (TargetLayout::Ring, 7),
            "a prime count is a ring"
        );
        for n in 1..=16 {
            assert_eq!(
                plant_config(Some(n)).target.point_count(),
                n,
                "--points {n} gives {n} points"
            );
        }
    }

    #[test]
    fn rt_flags_are_spelled_like_servod_and_viper_sim_spell_them() {
        let f = RtArgs {
            priority: Some(80),
            cpu: Some(1),
            lock_memory: true,
            spin_us: Some(50),
        }
        .flags();
        assert_eq!(
            f,
            [
                "--rt-priority",
                "80",
                "--cpu",
                "1",
                "--lock-memory",
                "--spin-us",
                "50"
            ],
            "pass-through flags"
        );
        assert!(RtArgs::default().flags().is_empty(), "nothing asked");
    }
}
