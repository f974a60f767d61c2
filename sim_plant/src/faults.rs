//! Injected faults (`PlantFault`), each active until an expiry time on the
//! plant's clock (simulated time, which follows wall time in real-time mode).

use shm_types::PlantFault;

/// Number of `PlantFault` kinds.
pub const N_FAULTS: usize = PlantFault::ALL.len();

/// Why a fault injection was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FaultError {
    #[error("fault duration must be finite and ≥ 0 s (0 clears the fault)")]
    Duration,
}

/// Expiry time of each fault kind, ns (`None`: inactive).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultSet {
    until_ns: [Option<u64>; N_FAULTS],
}

fn index(f: PlantFault) -> usize {
    f.code() as usize % N_FAULTS
}

impl FaultSet {
    /// Activates `fault` for `duration_s` from `now_ns`; 0 s clears it.
    pub fn inject(
        &mut self,
        fault: PlantFault,
        now_ns: u64,
        duration_s: f64,
    ) -> Result<(), FaultError> {
        if !duration_s.is_finite() || duration_s < 0.0 {
            return Err(FaultError::Duration);
        }
        let i = index(fault);
        self.until_ns[i] = if duration_s == 0.0 {
            None
        } else {
            // Float → int casts saturate, so a huge duration means "for ever".
            Some(now_ns.saturating_add((duration_s * 1e9) as u64))
        };
        Ok(())
    }

    /// True while `fault` is active at `now_ns`.
    pub fn active(&self, fault: PlantFault, now_ns: u64) -> bool {
        matches!(self.until_ns[index(fault)], Some(t) if now_ns < t)
    }

    /// Bit `code` set for each fault active at `now_ns`.
    pub fn active_bits(&self, now_ns: u64) -> u32 {
        PlantFault::ALL
            .iter()
            .filter(|f| self.active(**f, now_ns))
            .fold(0, |bits, f| bits | (1 << f.code()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fault_is_active_for_its_duration_only() {
        let mut f = FaultSet::default();
        f.inject(PlantFault::SensorNan, 1_000, 0.002)
            .expect("a valid duration is accepted");
        assert!(
            f.active(PlantFault::SensorNan, 1_000),
            "active at injection"
        );
        assert!(
            f.active(PlantFault::SensorNan, 2_000_999),
            "active just before expiry"
        );
        assert!(
            !f.active(PlantFault::SensorNan, 2_001_000),
            "inactive at expiry"
        );
        assert!(
            !f.active(PlantFault::JointInf, 1_500),
            "other faults stay inactive"
        );
        assert!(
            f.inject(PlantFault::JointInf, 0, f64::NAN).is_err(),
            "NaN duration refused"
        );
    }
}
