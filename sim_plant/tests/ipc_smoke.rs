//! Multi-process smoke test: the real `viper-sim` binary on a unique
//! namespace publishes joint states at about 1 kHz, follows a velocity
//! command, answers `plant_control`, and stops cleanly on SIGTERM.

use iceoryx2::prelude::*;
use shm_types::{
    JointState, JointVelocityCommand, PlantRequest, PlantRequestCode, ResponseCode, ServiceNames,
};
use sim_plant::io::{open_plant_control, open_pubsub, quiet_iceoryx2_logs};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Kills the plant if the test fails before stopping it.
struct PlantProcess(Option<Child>);

impl Drop for PlantProcess {
    fn drop(&mut self) {
        if let Some(child) = self.0.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn unique_namespace() -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("simtest-{}-{nanos}", std::process::id())
}

/// Newest joint state, waiting up to `timeout` for one.
fn newest<S: iceoryx2::service::Service>(
    sub: &iceoryx2::port::subscriber::Subscriber<S, JointState, ()>,
    timeout: Duration,
) -> Option<JointState> {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        let mut last = None;
        while let Ok(Some(s)) = sub.receive() {
            last = Some(*s);
        }
        if last.is_some() {
            return last;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
    None
}

#[test]
fn the_plant_binary_publishes_at_about_1_khz_follows_commands_and_stops_on_sigterm() {
    let ns = unique_namespace();
    let child = Command::new(env!("CARGO_BIN_EXE_viper-sim"))
        .args([
            "--namespace",
            &ns,
            "--duration-s",
            "30",
            "--log-level",
            "warn",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .expect("viper-sim starts");
    let mut plant = PlantProcess(Some(child));
    quiet_iceoryx2_logs();
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .expect("test node");
    let names = ServiceNames::new(&ns).expect("valid namespace");
    let sub = open_pubsub::<JointState>(&node, &names.joint_state)
        .expect("joint_state service")
        .subscriber_builder()
        .create()
        .expect("subscriber");

    let first = newest(&sub, Duration::from_secs(10)).expect("a joint state within 10 s");
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs(1));
    let second = newest(&sub, Duration::from_secs(1)).expect("joint states keep coming");
    let rate_hz = (second.seq - first.seq) as f64 / t0.elapsed().as_secs_f64();
    assert!(
        (400.0..1100.0).contains(&rate_hz),
        "about 1 kHz expected, got {rate_hz:.0} Hz"
    );
    assert!(
        second.validate().is_ok(),
        "published joint states are valid"
    );

    let cmd_pub = open_pubsub::<JointVelocityCommand>(&node, &names.joint_velocity)
        .expect("joint_velocity service")
        .publisher_builder()
        .create()
        .expect("publisher");
    let q_before = second.q[5];
    let start = Instant::now();
    let mut seq = 0;
    while start.elapsed() < Duration::from_millis(300) {
        seq += 1;
        let js = newest(&sub, Duration::from_secs(1)).expect("joint states while commanding");
        let cmd = JointVelocityCommand {
            seq,
            dq: [0.0, 0.0, 0.0, 0.0, 0.0, 0.2, 0.0],
            joint_seq: js.seq,
            joint_stamp_ns: js.stamp_ns,
            ..JointVelocityCommand::default()
        };
        cmd_pub.send_copy(cmd).expect("command sent");
        std::thread::sleep(Duration::from_millis(1));
    }
    let moved = newest(&sub, Duration::from_secs(1))
        .expect("state after commanding")
        .q[5]
        - q_before;
    assert!(
        (0.03..0.09).contains(&moved),
        "0.2 rad/s for 0.3 s moves joint 6 ≈ 0.06 rad, got {moved}"
    );

    let client = open_plant_control(&node, &names.plant_control)
        .expect("plant_control service")
        .client_builder()
        .create()
        .expect("client");
    let request = PlantRequest {
        code: PlantRequestCode::Status.code(),
        id: 42,
        ..PlantRequest::default()
    };
    let pending = client.send_copy(request).expect("request sent");
    let end = Instant::now() + Duration::from_secs(5);
    let response = loop {
        if let Ok(Some(r)) = pending.receive() {
            break *r.payload();
        }
        assert!(Instant::now() < end, "no plant_control response within 5 s");
        std::thread::sleep(Duration::from_millis(1));
    };
    assert_eq!(
        (response.code, response.id),
        (ResponseCode::Ok.code(), 42),
        "status answered"
    );

    let child = plant.0.take().expect("still running");
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let out = child.wait_with_output().expect("plant exits");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "SIGTERM is a clean stop (exit 0), got {:?}: {stderr}",
        out.status
    );
    assert!(
        stderr.contains("command latency"),
        "the latency summary is printed: {stderr}"
    );
}
