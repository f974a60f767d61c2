//! Finite but implausible samples, the plant's watchdog and another
//! commander, at the controller (no I/O): each gets its own named fault and
//! zero velocity, and servoing resumes with a ramp once the cause is gone.

use daemon::controller::{Controller, ControllerConfig};
use servo::task::TaskConfig;
use shm_types::{fault, plant_flag, JointState, SensorSample};
use sim_plant::{Plant, PlantConfig, Stamp};

const NOW_NS: u64 = 5_000_000_000;
const PERIOD_NS: u64 = 1_000_000;

/// classic at λ = 0.5 with a 0.1 s ramp.
fn controller() -> Controller {
    let config = ControllerConfig {
        initial_scheme: "classic".into(),
        blend_s: 0.1,
        ..ControllerConfig::default()
    };
    Controller::new(config, TaskConfig::default()).expect("classic")
}

/// The default scene's samples at `seq`, stamped `NOW_NS + seq` periods.
fn samples(seq: u64) -> (JointState, SensorSample) {
    let mut plant = Plant::new(PlantConfig::default()).expect("default plant");
    let out = plant.sample(Stamp {
        seq,
        stamp_ns: NOW_NS + seq * PERIOD_NS,
    });
    (out.joint.expect("joint"), out.sensor.expect("sensor"))
}

/// Steps healthy samples `seqs`, answering as the plant would (applied = last sent).
fn healthy(ctl: &mut Controller, seqs: core::ops::Range<u64>) {
    for k in seqs {
        let (mut j, s) = samples(k);
        j.applied_command_seq = ctl.command.seq;
        ctl.step(NOW_NS + k * PERIOD_NS, Some(&j), Some(&s));
        assert_eq!(
            ctl.fault(),
            0,
            "healthy tick {k}: {}",
            fault::describe(ctl.fault())
        );
    }
}

fn norm(dq: &[f64]) -> f64 {
    dq.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// One bad tick after 200 healthy ones: the named bit alone, zero velocity.
fn bad_tick(what: &str, bit: u32, spoil: impl Fn(&mut JointState, &mut SensorSample)) {
    let mut ctl = controller();
    healthy(&mut ctl, 1..200);
    assert!(norm(&ctl.command.dq) > 1e-4, "{what}: servoing before");
    let (mut j, mut s) = samples(200);
    j.applied_command_seq = ctl.command.seq;
    spoil(&mut j, &mut s);
    let dq = ctl.step(NOW_NS + 200 * PERIOD_NS, Some(&j), Some(&s)).dq;
    assert_eq!(
        ctl.fault(),
        bit,
        "{what}: expected {}, got {}",
        fault::describe(bit),
        fault::describe(ctl.fault())
    );
    assert!(
        dq.iter().all(|v| *v == 0.0),
        "{what}: zero velocity, got {dq:?}"
    );
    assert_eq!(ctl.telemetry.fault & bit, bit, "{what}: telemetry names it");
    assert_eq!(ctl.status().fault & bit, bit, "{what}: status names it");
}

#[test]
fn joint_positions_far_outside_the_models_limits_are_implausible() {
    bad_tick("q = 1e300", fault::JOINTS_IMPLAUSIBLE, |j, _| {
        j.q[1] = 1e300
    });
    bad_tick(
        "q 1 rad below the limit",
        fault::JOINTS_IMPLAUSIBLE,
        |j, _| j.q[0] = j.q_min[0] - 1.0,
    );
}

#[test]
fn limits_wider_than_the_model_or_another_joint_count_are_a_model_mismatch() {
    bad_tick("limits ±1e308", fault::MODEL_MISMATCH, |j, _| {
        j.q_min.fill(-1e308);
        j.q_max.fill(1e308);
    });
    bad_tick(
        "5 joints for a 6-joint model",
        fault::MODEL_MISMATCH,
        |j, _| j.n_joints = 5,
    );
}

#[test]
fn a_target_model_at_1e300_m_is_implausible() {
    bad_tick(
        "model point at 1e300 m",
        fault::TARGET_IMPLAUSIBLE,
        |_, s| s.o_p_points_m[0] = [1e300, 0.0, 0.0],
    );
    bad_tick(
        "target pose at 1e300 m",
        fault::TARGET_IMPLAUSIBLE,
        |_, s| s.c_t_o_m[2] = 1e300,
    );
}

#[test]
fn a_seq_or_a_stamp_going_backwards_is_out_of_order() {
    bad_tick("joint seq back", fault::OUT_OF_ORDER, |j, _| j.seq = 3);
    bad_tick("joint stamp back", fault::OUT_OF_ORDER, |j, _| {
        j.stamp_ns -= 5 * PERIOD_NS
    });
    bad_tick("camera seq back", fault::OUT_OF_ORDER, |_, s| s.seq = 3);
}

#[test]
fn after_the_plants_watchdog_stopped_the_arm_servod_ramps_up_instead_of_stepping() {
    let mut ctl = controller();
    healthy(&mut ctl, 1..300);
    let before = norm(&ctl.command.dq);
    assert!(before > 1e-4, "servoing before: {before}");
    // servod was stopped: the watchdog stopped the arm meanwhile.
    let (mut j, s) = samples(900);
    j.plant_flags |= plant_flag::WATCHDOG;
    j.applied_command_seq = ctl.command.seq;
    let dq = ctl.step(NOW_NS + 900 * PERIOD_NS, Some(&j), Some(&s)).dq;
    assert_eq!(
        ctl.fault(),
        fault::PLANT_WATCHDOG,
        "{}",
        fault::describe(ctl.fault())
    );
    assert!(
        dq.iter().all(|v| *v == 0.0),
        "zero while the watchdog holds the arm: {dq:?}"
    );
    // The plant applied that zero command: the flag is gone.
    let (mut j, s) = samples(901);
    j.applied_command_seq = ctl.command.seq;
    let first = norm(&ctl.step(NOW_NS + 901 * PERIOD_NS, Some(&j), Some(&s)).dq);
    assert_eq!(ctl.fault(), 0, "healthy again");
    assert!(
        first < 0.05 * before,
        "the first command after the watchdog ramps from zero: {first} vs {before} before"
    );
}

#[test]
fn a_command_the_plant_applied_that_servod_never_sent_is_a_foreign_command() {
    let mut ctl = controller();
    healthy(&mut ctl, 1..200);
    let (mut j, s) = samples(200);
    j.applied_command_seq = ctl.command.seq + 1000;
    let dq = ctl.step(NOW_NS + 200 * PERIOD_NS, Some(&j), Some(&s)).dq;
    assert_eq!(
        ctl.fault(),
        fault::FOREIGN_COMMAND,
        "{}",
        fault::describe(ctl.fault())
    );
    assert!(dq.iter().all(|v| *v == 0.0), "zero velocity: {dq:?}");
    // The fault holds a while after the last sighting, so status sees it.
    let (mut j, s) = samples(201);
    j.applied_command_seq = ctl.command.seq;
    ctl.step(NOW_NS + 201 * PERIOD_NS, Some(&j), Some(&s));
    assert_eq!(
        ctl.fault(),
        fault::FOREIGN_COMMAND,
        "still named a tick later"
    );
    // A seq far older than servod's own is foreign too.
    let mut ctl = controller();
    healthy(&mut ctl, 1..400);
    let (mut j, s) = samples(400);
    j.applied_command_seq = 7;
    ctl.step(NOW_NS + 400 * PERIOD_NS, Some(&j), Some(&s));
    assert_eq!(ctl.fault(), fault::FOREIGN_COMMAND, "seq 7 at tick 400");
}

#[test]
fn a_restarted_daemon_does_not_take_the_previous_daemons_last_command_as_foreign() {
    let mut ctl = controller();
    for k in 1..50 {
        let (mut j, s) = samples(k);
        // The plant still reports what the previous daemon sent last, until
        // it applies one of ours.
        j.applied_command_seq = if k < 5 { 123_456 } else { ctl.command.seq };
        ctl.step(NOW_NS + k * PERIOD_NS, Some(&j), Some(&s));
        assert_eq!(ctl.fault() & fault::FOREIGN_COMMAND, 0, "tick {k}");
    }
}

#[test]
fn a_nan_desired_pose_is_named_as_such_not_as_too_few_points() {
    let task = TaskConfig {
        cd_m_o: kinematics::twist::pose([0.0, 0.0, f64::NAN], [0.0; 3]),
        ..TaskConfig::default()
    };
    let config = ControllerConfig {
        initial_scheme: "classic".into(),
        ..ControllerConfig::default()
    };
    let mut ctl = Controller::new(config, task).expect("classic");
    let (j, s) = samples(1);
    let dq = ctl.step(NOW_NS + PERIOD_NS, Some(&j), Some(&s)).dq;
    assert_eq!(
        ctl.fault(),
        fault::DESIRED_POSE_INVALID,
        "a NaN desired pose: {}",
        fault::describe(ctl.fault())
    );
    assert!(dq.iter().all(|v| *v == 0.0), "zero velocity: {dq:?}");
}
