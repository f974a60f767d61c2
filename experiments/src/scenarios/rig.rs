//! `Rig`: the plant stepped in lockstep by a scenario that builds the law's
//! `TickInput` itself, for the paper set-ups the daemon's task builder does
//! not offer (a point with a fixed depth estimate, moment-like features, the
//! 2-D robot's position task). The plant is the same `sim_plant::Plant`
//! (saturation, hard limits, cameras); only the task is scenario code.

use shm_types::{JointState, JointVelocityCommand, SensorSample, MAX_JOINTS};
use sim_plant::{Plant, PlantConfig, Stamp};

/// A plant driven one period at a time by explicit joint velocities.
pub struct Rig {
    pub plant: Plant,
    seq: u64,
}

impl Rig {
    pub fn new(cfg: PlantConfig) -> anyhow::Result<Self> {
        let mut plant = Plant::new(cfg).map_err(|e| anyhow::anyhow!("plant: {e}"))?;
        plant.set_lockstep(true);
        Ok(Self { plant, seq: 0 })
    }

    /// The samples of this instant (no fault is ever injected here).
    pub fn observe(&mut self) -> (JointState, SensorSample) {
        self.seq += 1;
        let period_ns = (self.plant.period_s() * 1e9).round() as u64;
        let out = self.plant.sample(Stamp {
            seq: self.seq,
            stamp_ns: self.seq * period_ns,
        });
        (
            out.joint.unwrap_or_else(|| self.plant.joint_state()),
            out.sensor.unwrap_or_else(|| self.plant.sensor_sample()),
        )
    }

    /// Applies `dq` (n values) for one period.
    pub fn apply(&mut self, dq: &[f64]) {
        let mut cmd = JointVelocityCommand {
            seq: self.seq,
            tick: self.seq,
            ..JointVelocityCommand::default()
        };
        let n = dq.len().min(MAX_JOINTS);
        cmd.dq[..n].copy_from_slice(&dq[..n]);
        let dt = self.plant.period_s();
        self.plant.step(Some(&cmd), dt);
    }

    pub fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    pub fn dof(&self) -> usize {
        self.plant.limits().dof
    }
}

/// Distance of each joint to its limits as Marchand 1996 plots it:
/// (q − q_end)/(q_max − q_end), q_end the middle of the range (−1 and 1 at
/// the limits).
pub fn normalized_position(q: f64, q_min: f64, q_max: f64) -> f64 {
    let mid = 0.5 * (q_min + q_max);
    (q - mid) / (q_max - mid)
}
