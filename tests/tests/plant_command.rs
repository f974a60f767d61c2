//! `servoctl plant` serves the plant side of a rig (issue 20): a plant that
//! starts stopped, as a real arm does, is enabled by the operator and then
//! servoed; an e-stop stops it again. And the cross-parameter mistakes are
//! refused by `servoctl` and servod naming both keys.

use serde_json::Value;
use std::time::Duration;
use tests::{now_ns, watch_commands, Rig};

fn faults(status: &Value) -> Vec<String> {
    status["faults"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn servoctl_plant_enables_a_stopped_plant_and_servod_then_servoes() {
    let mut rig = Rig::new("plant-cmd");
    rig.start_plant(&["--start-stopped"]);
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    let commands = watch_commands(&rig.ns);

    let stopped = rig.servoctl_json(&["plant", "status"]);
    assert_eq!(
        stopped["plant_state"], "stopped",
        "starts stopped: {stopped}"
    );
    assert_eq!(stopped["code"], "ok", "status answered: {stopped}");
    rig.wait_status(Duration::from_secs(5), "plant-not-ready", |s| {
        faults(s).iter().any(|f| f == "plant-not-ready")
    });
    let text = rig.servoctl(&["plant", "status"]);
    assert!(
        String::from_utf8_lossy(&text.stdout).contains("state stopped"),
        "the text names the state: {}",
        String::from_utf8_lossy(&text.stdout)
    );

    let enabled = rig.servoctl_json(&["plant", "enable"]);
    assert_eq!(enabled["plant_state"], "velocity-control", "{enabled}");
    rig.wait_status(Duration::from_secs(5), "servoing once enabled", |s| {
        faults(s).is_empty()
    });
    let t = now_ns();
    commands.wait_for(t, Duration::from_secs(5), "a moving command", |c| {
        c.dq.iter().any(|v| *v != 0.0)
    });
    let applied = rig.servoctl_json(&["plant", "status"]);
    assert!(
        applied["applied_command_seq"]
            .as_u64()
            .is_some_and(|s| s > 0),
        "the plant applies servod's commands: {applied}"
    );

    let stopped = rig.servoctl_json(&["plant", "estop"]);
    assert_eq!(stopped["plant_state"], "emergency-stop", "{stopped}");
    assert_eq!(
        stopped["applied_command_seq"], 0,
        "e-stopped: no command applied"
    );
    rig.wait_status(Duration::from_secs(5), "plant-not-ready after estop", |s| {
        faults(s).iter().any(|f| f == "plant-not-ready")
    });
    std::thread::sleep(Duration::from_millis(100));
    let t = now_ns();
    std::thread::sleep(Duration::from_millis(300));
    let moving = commands
        .since(t)
        .iter()
        .filter(|c| c.dq.iter().any(|v| *v != 0.0))
        .count();
    assert_eq!(moving, 0, "zero velocity while e-stopped");
    let stop = rig.servoctl_json(&["plant", "stop"]);
    assert_eq!(stop["plant_state"], "stopped", "{stop}");
    let bad = rig.servoctl(&["plant", "reboot"]);
    assert_eq!(
        bad.status.code(),
        Some(2),
        "an unknown action is a usage error"
    );
}

#[test]
fn cross_parameter_mistakes_at_servoctl_are_refused_naming_both_keys() {
    let mut rig = Rig::new("plant-xp");
    rig.start_plant(&[]);
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    let cases: [(&[&str], &[&str]); 4] = [
        (
            &["target", "--translation", "0", "0", "1e-300"],
            &["0.01 m"],
        ),
        (&["set", "fusion.e_0", "0.9"], &["fusion.e_0", "fusion.e_1"]),
        (
            &["set", "weighted.rho_a_joint", "0.4"],
            &["weighted.rho_a_joint", "weighted.rho_joint"],
        ),
        (
            &["set", "fusion.rho_a", "0.3"],
            &["fusion.rho_a", "fusion.rho"],
        ),
    ];
    for (args, mentions) in cases {
        let out = rig.servoctl(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?} refused: {err}");
        for m in mentions {
            assert!(err.contains(m), "{args:?}: the error names {m}: {err}");
        }
    }
    // The adaptive gain: λ(∞) above λ(0) is refused once the gain is adaptive.
    let ok = rig.servoctl(&["set", "weighted.lambda_inf", "0.2"]);
    assert!(
        ok.status.success(),
        "λ∞ below λ: {}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let ok = rig.servoctl(&["set", "weighted.gain", "adaptive"]);
    assert!(
        ok.status.success(),
        "adaptive: {}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let out = rig.servoctl(&["set", "weighted.lambda_inf", "5"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "λ(∞) > λ(0) refused: {err}");
    assert!(
        err.contains("weighted.lambda_inf") && err.contains("weighted.lambda ="),
        "both keys: {err}"
    );
}
