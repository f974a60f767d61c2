//! Names of the bit sets that travel as integers (fault bits, real-time
//! options), for the JSON records and the text of `servoctl`.

use shm_types::{fault, PlantState, RobotCode};

/// Names of the real-time option bits in `StatusSnapshot::rt_*`.
pub const RT_OPTIONS: [(u32, &str); 3] = [(1, "sched-fifo"), (2, "mlockall"), (4, "affinity")];

/// Names of the set fault bits.
pub fn fault_names(bits: u32) -> Vec<&'static str> {
    fault::NAMES
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
        .collect()
}

/// Names of the set real-time option bits.
pub fn rt_names(bits: u32) -> Vec<&'static str> {
    RT_OPTIONS
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
        .collect()
}

/// Name of a plant state code.
pub fn plant_state_name(code: u32) -> &'static str {
    match PlantState::try_from(code) {
        Ok(PlantState::Stopped) => "stopped",
        Ok(PlantState::VelocityControl) => "velocity-control",
        Ok(PlantState::EmergencyStop) => "emergency-stop",
        Err(_) => "unknown",
    }
}

/// Name of a robot code.
pub fn robot_name(code: u32) -> &'static str {
    match RobotCode::try_from(code) {
        Ok(RobotCode::ViperS850) => "viper-s850",
        Ok(RobotCode::Gantry6) => "gantry6",
        Ok(RobotCode::Cartesian2d) => "cartesian2d",
        Ok(RobotCode::PandaDh) => "panda_dh",
        Ok(RobotCode::Urdf) => "urdf",
        Err(_) => "unknown",
    }
}
