//! In-process behaviour of `Plant` (no IPC): servo saturation, hard limits,
//! watchdog, command rejection, projection of the default scene, faults,
//! requests and configuration parsing.

use kinematics::Viper850;
use shm_types::{
    limit, plant_flag, JointVelocityCommand, PlantFault, PlantRequest, PlantRequestCode,
    PlantState, ResponseCode,
};
use sim_plant::{Plant, PlantConfig, Stamp, TargetLayout};

const DT: f64 = 0.001;

/// A command of the six Viper joints (the seventh entry zero).
fn command(seq: u64, dq6: [f64; 6]) -> JointVelocityCommand {
    let mut dq = [0.0; shm_types::MAX_JOINTS];
    dq[..6].copy_from_slice(&dq6);
    JointVelocityCommand {
        seq,
        dq,
        ..JointVelocityCommand::default()
    }
}

fn plant() -> Plant {
    Plant::new(PlantConfig::default()).expect("the default configuration is valid")
}

#[test]
fn saturation_scales_the_whole_command_and_keeps_its_direction() {
    let mut p = plant();
    let dq_max = p.limits().dq_max;
    let cmd = [10.0, -5.0, 2.0, 0.0, 0.1, 0.0];
    p.step(Some(&command(1, cmd)), DT);
    let dq = p.dq();
    let scale = dq[0] / cmd[0];
    assert!(
        scale > 0.0 && scale < 1.0,
        "the command was reduced, scale {scale}"
    );
    for i in 0..6 {
        assert!(
            dq[i].abs() <= dq_max[i] * (1.0 + 1e-12),
            "joint {} within its maximum",
            i + 1
        );
        assert!(
            (dq[i] - scale * cmd[i]).abs() < 1e-12,
            "joint {} scaled by the same factor",
            i + 1
        );
    }
    let flags = p.joint_state().limit_flags;
    let saturated = (0..6).filter(|&i| flags[i] & limit::SATURATED != 0).count();
    assert!(
        saturated >= 1,
        "the joint setting the scale is flagged SATURATED"
    );
    assert_eq!(
        p.counters().saturated_steps,
        1,
        "one saturated step counted"
    );
}

#[test]
fn a_joint_driven_into_its_limit_stops_on_it_and_latches_limit_hit() {
    let mut cfg = PlantConfig::default();
    let (mut q_min, mut q_max) = (Viper850::default().q_min, Viper850::default().q_max);
    (q_min[0], q_max[0]) = (-0.05, 0.05);
    cfg.limits.q_min = Some(q_min[..6].to_vec());
    cfg.limits.q_max = Some(q_max[..6].to_vec());
    let mut p = Plant::new(cfg).expect("narrow limits are valid");
    for k in 0..2000 {
        p.step(Some(&command(k, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0])), DT);
        assert!(
            p.q()[0] <= 0.05,
            "step {k}: joint 1 at {} crossed q_max",
            p.q()[0]
        );
    }
    let js = p.joint_state();
    assert_eq!(p.q()[0], 0.05, "joint 1 rests exactly on its limit");
    assert_eq!(js.dq[0], 0.0, "its reported velocity is zero");
    assert_eq!(
        js.limit_flags[0] & limit::AT_UPPER,
        limit::AT_UPPER,
        "AT_UPPER set"
    );
    assert!(p.limit_hit(), "limit_hit latched");
    for k in 0..100 {
        p.step(
            Some(&command(3000 + k, [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
            DT,
        );
    }
    let js = p.joint_state();
    assert!(
        p.q()[0] < 0.05,
        "the joint leaves the limit when commanded away"
    );
    assert_eq!(
        js.limit_flags[0] & limit::AT_UPPER,
        0,
        "AT_UPPER cleared away from the limit"
    );
    assert_ne!(
        js.plant_flags & plant_flag::LIMIT_HIT,
        0,
        "LIMIT_HIT stays latched"
    );
}

#[test]
fn the_watchdog_zeroes_the_velocity_after_its_timeout() {
    let mut p = plant();
    let v = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1];
    p.step(Some(&command(1, v)), DT);
    for k in 1..=10 {
        p.step(None, DT);
        assert_eq!(
            p.dq()[5],
            0.1,
            "step {k}: the last command is held within 10 ms"
        );
    }
    p.step(None, DT);
    assert_eq!(p.dq()[5], 0.0, "11 ms without a command: zero velocity");
    assert!(p.watchdog_active(), "watchdog active");
    assert_ne!(
        p.joint_state().plant_flags & plant_flag::WATCHDOG,
        0,
        "WATCHDOG flag published"
    );
    p.step(Some(&command(2, v)), DT);
    assert_eq!(p.dq()[5], 0.1, "a fresh command moves the arm again");
    assert_eq!(
        p.joint_state().plant_flags & plant_flag::WATCHDOG,
        0,
        "WATCHDOG cleared"
    );
    assert_eq!(p.counters().watchdog_trips, 1, "one trip counted");
}

#[test]
fn applied_command_seq_is_0_whenever_no_command_of_servods_is_applied() {
    let mut p = plant();
    p.step(None, DT);
    let js = p.joint_state();
    assert_eq!(js.applied_command_seq, 0, "before the first command");
    assert_ne!(
        js.plant_flags & plant_flag::WATCHDOG,
        0,
        "the watchdog holds from start: WATCHDOG before the first command"
    );
    let v = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1];
    p.step(Some(&command(1, v)), DT);
    assert_eq!(p.joint_state().applied_command_seq, 1, "seq 1 applied");
    for _ in 0..11 {
        p.step(None, DT);
    }
    assert!(p.watchdog_active(), "the watchdog stopped the arm");
    assert_eq!(
        p.joint_state().applied_command_seq,
        0,
        "during the watchdog stop: nothing applied"
    );
    p.step(Some(&command(2, v)), DT);
    assert_eq!(p.joint_state().applied_command_seq, 2, "resumed with seq 2");
    p.set_state(shm_types::PlantState::Stopped);
    assert_eq!(
        p.joint_state().applied_command_seq,
        0,
        "stopped: nothing applied"
    );
}

#[test]
fn a_non_finite_command_is_rejected_and_treated_as_absent() {
    let mut p = plant();
    let q0 = p.q();
    p.step(Some(&command(1, [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])), DT);
    assert_eq!(p.q(), q0, "no motion from a rejected command");
    p.step(Some(&command(2, [0.0, 0.2, 0.0, 0.0, 0.0, 0.0])), DT);
    p.step(
        Some(&command(3, [0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0])),
        DT,
    );
    assert_eq!(p.dq()[1], 0.2, "the previous valid command is held instead");
    assert_eq!(
        p.joint_state().applied_command_seq,
        2,
        "applied seq is the valid one"
    );
    assert_eq!(
        p.counters().commands_rejected,
        2,
        "both bad commands counted"
    );
    let mut bad_version = command(4, [0.0; 6]);
    bad_version.format_version = 99;
    assert!(
        p.receive_command(&bad_version).is_err(),
        "a foreign format version is rejected"
    );
    assert!(
        p.joint_state().validate().is_ok(),
        "the state stays finite and valid"
    );
}

#[test]
fn the_default_scene_shows_all_four_points_and_every_marker() {
    let mut p = plant();
    let out = p.sample(Stamp {
        seq: 7,
        stamp_ns: 123,
    });
    let s = out.sensor.expect("no dropout by default");
    let j = out.joint.expect("no dropout by default");
    assert!(
        s.validate().is_ok(),
        "the sample is well formed: {:?}",
        s.validate()
    );
    assert!(
        j.validate().is_ok(),
        "the joint state is well formed: {:?}",
        j.validate()
    );
    assert_eq!(s.n_points, 4, "square target");
    assert_eq!(
        s.visible_points(),
        4,
        "all points visible: {:?}",
        s.points()
    );
    assert_eq!(
        (s.seq, s.joint_seq, j.seq),
        (7, 7, 7),
        "one seq for both samples"
    );
    assert_eq!(
        (s.stamp_ns, j.stamp_ns),
        (123, 123),
        "one stamp for both samples"
    );
    let z = s.c_t_o_m[2];
    assert!(
        (z - 0.65).abs() < 1e-9,
        "cMo at q0 is the configured pose, z = {z}"
    );
    for p in s.points() {
        assert!(
            p.z_m > 0.5 && p.z_m < 0.8,
            "depth about 0.65 m, got {}",
            p.z_m
        );
    }
    assert_eq!(s.n_markers, 30, "30 eye-to-hand markers");
    let seen = s.markers().iter().filter(|m| m.visible == 1).count();
    assert_eq!(seen, 30, "the eye-to-hand camera sees every marker at q0");
}

#[test]
fn points_behind_the_camera_or_outside_the_image_are_not_visible() {
    let mut cfg = PlantConfig::default();
    cfg.target.c_t_o_m = [0.25, 0.0, 0.65];
    cfg.target.c_thetau_o_rad = [0.0; 3];
    let s = Plant::new(cfg.clone()).expect("valid").sensor_sample();
    let visible: Vec<u32> = s.points().iter().map(|p| p.visible).collect();
    assert_eq!(
        visible,
        [1, 0, 0, 1],
        "the right column (u > 640 px) is outside the image"
    );
    cfg.target.c_t_o_m = [0.0, 0.0, -0.5];
    let s = Plant::new(cfg).expect("valid").sensor_sample();
    assert_eq!(
        s.visible_points(),
        0,
        "a target behind the camera is invisible"
    );
    assert!(s.validate().is_ok(), "invisible points are still finite");
}

#[test]
fn an_occluder_on_the_line_of_sight_hides_a_point() {
    let mut cfg = PlantConfig::default();
    cfg.target.c_t_o_m = [0.0, 0.0, 0.6];
    cfg.target.c_thetau_o_rad = [0.0; 3];
    cfg.occluder.enabled = true;
    cfg.occluder.radius_m = 0.02;
    // Halfway between the camera (o-frame z = −0.6) and point 0 (−0.1, −0.1, 0).
    cfg.occluder.o_p_start_m = [-0.05, -0.05, -0.3];
    let s = Plant::new(cfg).expect("valid").sensor_sample();
    let visible: Vec<u32> = s.points().iter().map(|p| p.visible).collect();
    assert_eq!(visible, [0, 1, 1, 1], "only point 0 is hidden");
    assert_eq!(
        (s.occluder.present, s.occluder.visible),
        (1, 1),
        "occluder reported"
    );
    assert!(
        (s.occluder.centre.z_m - 0.3).abs() < 1e-9,
        "occluder depth 0.3 m"
    );
}

#[test]
fn a_twelve_point_grid_is_laid_out_and_seen() {
    let mut cfg = PlantConfig::default();
    cfg.target.layout = TargetLayout::Grid;
    let s = Plant::new(cfg).expect("valid").sensor_sample();
    assert_eq!(s.n_points, 12, "3 × 4 grid");
    assert_eq!(s.visible_points(), 12, "all grid points visible");
    let xs: Vec<f64> = s.o_p_points_m[..4].iter().map(|p| p[0]).collect();
    assert!(
        (xs[3] - xs[0] - 0.2).abs() < 1e-12,
        "the grid is 0.2 m wide: {xs:?}"
    );
}

#[test]
fn commands_are_ignored_while_stopped_until_enabled() {
    let cfg = PlantConfig {
        start_stopped: true,
        ..PlantConfig::default()
    };
    let mut p = Plant::new(cfg).expect("valid");
    let q0 = p.q();
    p.step(Some(&command(1, [0.1; 6])), DT);
    assert_eq!(p.q(), q0, "stopped: no motion");
    assert_eq!(p.counters().commands_ignored, 1, "ignored command counted");
    let mut req = PlantRequest {
        code: PlantRequestCode::Enable.code(),
        id: 9,
        ..PlantRequest::default()
    };
    let out = p.handle_request(&req);
    assert_eq!(
        out.response.code,
        ResponseCode::Ok.code(),
        "enable accepted"
    );
    assert_eq!(out.response.id, 9, "id echoed");
    assert_eq!(p.state(), PlantState::VelocityControl, "velocity control");
    p.step(Some(&command(2, [0.1; 6])), DT);
    assert_ne!(p.q(), q0, "enabled: the arm moves");
    req.code = PlantRequestCode::EmergencyStop.code();
    p.handle_request(&req);
    let q1 = p.q();
    p.step(Some(&command(3, [0.1; 6])), DT);
    assert_eq!(p.q(), q1, "emergency stop: no motion");
    assert_eq!(
        p.joint_state().plant_state,
        PlantState::EmergencyStop.code(),
        "state published"
    );
}

#[test]
fn teleport_is_refused_once_the_arm_has_moved_under_velocity_control() {
    let mut p = plant();
    let mut target = p.q();
    target[0] += 0.1;
    let req = PlantRequest {
        code: PlantRequestCode::Teleport.code(),
        q: target,
        ..PlantRequest::default()
    };
    let out = p.handle_request(&req);
    assert_eq!(
        out.response.code,
        ResponseCode::Ok.code(),
        "teleport before the first command"
    );
    assert!(out.resample, "a teleport outdates the current sample");
    assert_eq!(p.q(), target, "joints moved");
    p.step(Some(&command(1, [0.0; 6])), DT);
    let out = p.handle_request(&req);
    assert_eq!(
        out.response.code,
        ResponseCode::Refused.code(),
        "refused while in velocity control"
    );
    let mut far = target;
    far[1] = 10.0;
    p.set_state(PlantState::Stopped);
    let out = p.handle_request(&PlantRequest { q: far, ..req });
    assert_eq!(
        out.response.code,
        ResponseCode::OutOfRange.code(),
        "beyond the limits"
    );
    assert!(
        out.response.message.to_string().contains("joint 2"),
        "the message names the joint"
    );
}

#[test]
fn bad_requests_get_error_responses() {
    let mut p = plant();
    let out = p.handle_request(&PlantRequest {
        code: 77,
        ..PlantRequest::default()
    });
    assert_eq!(
        out.response.code,
        ResponseCode::Malformed.code(),
        "unknown request code"
    );
    let fault = PlantRequest {
        code: PlantRequestCode::InjectFault.code(),
        fault: 42,
        duration_s: 1.0,
        ..PlantRequest::default()
    };
    assert_eq!(
        p.handle_request(&fault).response.code,
        ResponseCode::Malformed.code(),
        "unknown fault"
    );
    let nan = PlantRequest {
        fault: PlantFault::SensorNan.code(),
        duration_s: f64::NAN,
        ..fault
    };
    assert_eq!(
        p.handle_request(&nan).response.code,
        ResponseCode::OutOfRange.code(),
        "NaN duration"
    );
    let old = PlantRequest {
        format_version: 0,
        ..PlantRequest::default()
    };
    assert_eq!(
        p.handle_request(&old).response.code,
        ResponseCode::Malformed.code(),
        "old layout"
    );
}

#[test]
fn injected_faults_corrupt_the_outputs_for_their_duration() {
    let mut p = plant();
    p.sample(Stamp {
        seq: 1,
        stamp_ns: 10,
    });
    p.inject_fault(PlantFault::SensorNan, 0.002).expect("valid");
    p.inject_fault(PlantFault::JointDropout, 0.002)
        .expect("valid");
    p.inject_fault(PlantFault::SensorFrozen, 0.002)
        .expect("valid");
    p.step(None, DT);
    let out = p.sample(Stamp {
        seq: 2,
        stamp_ns: 20,
    });
    assert!(out.joint.is_none(), "joint dropout: nothing to publish");
    let s = out.sensor.expect("the sensor is frozen, not dropped");
    assert_eq!(
        (s.seq, s.stamp_ns),
        (1, 10),
        "frozen sensor repeats the old seq and stamp"
    );
    p.inject_fault(PlantFault::SensorFrozen, 0.0)
        .expect("0 s clears");
    let s = p
        .sample(Stamp {
            seq: 3,
            stamp_ns: 30,
        })
        .sensor
        .expect("published");
    assert!(s.validate().is_err(), "NaN points are malformed");
    p.step(None, DT);
    p.step(None, DT);
    let out = p.sample(Stamp {
        seq: 4,
        stamp_ns: 40,
    });
    assert!(
        out.joint.is_some() && out.sensor.expect("published").validate().is_ok(),
        "faults expired"
    );
    p.inject_fault(PlantFault::PointsHidden, 1.0)
        .expect("valid");
    p.inject_fault(PlantFault::JointInf, 1.0).expect("valid");
    let out = p.sample(Stamp {
        seq: 5,
        stamp_ns: 50,
    });
    assert_eq!(
        out.sensor.expect("published").visible_points(),
        1,
        "all but one point hidden"
    );
    assert!(
        out.joint.expect("published").validate().is_err(),
        "infinite q is malformed"
    );
}

#[test]
fn simulated_time_advances_by_whole_periods() {
    let mut p = plant();
    for _ in 0..1000 {
        p.step(None, p.period_s());
    }
    assert_eq!(
        p.time_ns(),
        1_000_000_000,
        "1000 periods of 1 ms are exactly 1 s"
    );
    assert_eq!(
        p.joint_state().sim_time_ns,
        1_000_000_000,
        "published sim time"
    );
}

#[test]
fn unknown_configuration_keys_are_rejected() {
    let err = PlantConfig::from_toml_str("robot = \"viper850\"\nwatchdog = 0.01\n").unwrap_err();
    assert!(
        err.to_string().contains("watchdog"),
        "the message names the key: {err}"
    );
    assert!(
        PlantConfig::from_toml_str("[target]\nsides = 4\n").is_err(),
        "nested unknown key"
    );
    assert!(
        PlantConfig::from_toml_str("robot = \"puma560\"\n").is_err(),
        "unknown robot"
    );
    let err = PlantConfig::from_toml_str("[limits]\nq_min = [0.0, 1.0]\n").unwrap_err();
    assert!(
        err.to_string().contains("limits.q_min"),
        "wrong length names the key: {err}"
    );
}

#[test]
fn the_default_configuration_round_trips_through_toml() {
    let cfg = PlantConfig::default();
    let back = PlantConfig::from_toml_str(&cfg.to_toml()).expect("the printed config parses");
    assert_eq!(back, cfg, "same configuration after print and parse");
    let small = PlantConfig::from_toml_str(
        "watchdog_s = 0.02\n[target]\nlayout = \"ring\"\nn_points = 12\n",
    )
    .expect("partial configs take defaults for the rest");
    assert_eq!(small.target.point_count(), 12, "ring of 12");
    assert_eq!(small.period_s, 0.001, "default period kept");
}

#[test]
fn other_robot_models_build_from_their_names() {
    for (name, dof) in [("gantry6", 6usize), ("cartesian2d", 2)] {
        let cfg = PlantConfig {
            robot: name.to_string(),
            ..PlantConfig::default()
        };
        let mut p = Plant::new(cfg).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(p.joint_state().n_joints as usize, dof, "{name} joints");
        p.step(Some(&command(1, [0.01; 6])), DT);
        let js = p.joint_state();
        assert!(js.validate().is_ok(), "{name}: valid joint state");
        assert!(
            js.q[dof..].iter().all(|&q| q == 0.0),
            "{name}: unused joints stay zero"
        );
    }
}

#[test]
fn the_shipped_example_configuration_is_the_default_scene() {
    let text = include_str!("../viper-sim.example.toml");
    let cfg = PlantConfig::from_toml_str(text).expect("the example parses");
    assert_eq!(
        cfg,
        PlantConfig::default(),
        "the example documents the defaults"
    );
}

#[test]
fn a_urdf_robot_is_simulated_with_its_file_limits_and_publishes_the_urdf_code() {
    let cfg = PlantConfig {
        robot: concat!(
            "urdf:",
            env!("CARGO_MANIFEST_DIR"),
            "/../robots/panda/panda.urdf"
        )
        .into(),
        base_link: Some("panda_link0".into()),
        tip_link: Some("panda_link8".into()),
        q0: Some(vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]),
        ..PlantConfig::default()
    };
    let setup = cfg.joints().expect("the shipped Panda loads");
    assert_eq!(setup.dof, 7, "seven joints from panda_link0 to panda_link8");
    assert_eq!(setup.model.code(), shm_types::RobotCode::Urdf);
    let q_max = setup.model.robot().q_max();
    assert!(
        (q_max[0] - 2.8973).abs() < 1e-9,
        "joint 1 limit from the file: {}",
        q_max[0]
    );
    let no_tip = PlantConfig {
        tip_link: None,
        ..cfg
    };
    let err = no_tip
        .validate()
        .expect_err("a URDF robot needs its tip link");
    assert!(
        err.to_string().contains("tip"),
        "names the missing link: {err}"
    );
}
