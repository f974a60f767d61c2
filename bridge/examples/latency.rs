//! Measures what the bridge costs and what it adds, on this machine:
//!
//! 1. telemetry age (receive time − the loop's `stamp_ns`, same monotonic
//!    clock) seen by a local iceoryx2 subscriber polling like `servoctl
//!    watch`, and by a Zenoh subscriber connected to the bridge over
//!    loopback TCP;
//! 2. the loop's wake-up jitter, tick time and missed deadlines without the
//!    bridge, with a busy bridge (a Zenoh subscriber and a Foxglove client
//!    on every channel), and without it again (A-B-A, so that a drift of
//!    the machine shows as a difference between the two A phases).
//!
//! It starts its own real-time rig (viper-sim + servod at 1 kHz, not
//! lockstep) from the binaries of the same profile, so build them first:
//!
//! ```text
//! cargo build -p sim_plant -p daemon -p client -p bridge --bins
//! cargo run -p bridge --example latency -- 20
//! ```
//!
//! The argument is the length of each phase in seconds (default 20).

use serde_json::Value;
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tests::{Proc, Rig};
use zenoh::Wait;

fn percentiles(mut v: Vec<f64>) -> String {
    if v.is_empty() {
        return "no samples".into();
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    format!(
        "n = {:>6}  p50 {:>8.1}  p90 {:>8.1}  p99 {:>8.1}  p99.9 {:>8.1}  max {:>9.1}",
        v.len(),
        q(0.5),
        q(0.9),
        q(0.99),
        q(0.999),
        v[v.len() - 1]
    )
}

/// Local telemetry for `secs`: (age µs, wake jitter µs, tick µs, missed deadlines at the end).
fn local_phase(ns: &str, secs: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>, u64) {
    let session = session::rpc::Session::open(ns).expect("iceoryx2 session");
    let mut reader = session::telemetry::open_telemetry(&session).expect("telemetry");
    let (mut age, mut jitter, mut tick) = (Vec::new(), Vec::new(), Vec::new());
    let mut missed = 0;
    let end = Instant::now() + Duration::from_secs_f64(secs);
    while Instant::now() < end {
        while let Ok(Some(t)) = reader.next() {
            age.push(bridge::feed::now_ns().saturating_sub(t.stamp_ns) as f64 * 1e-3);
            jitter.push(t.wake_jitter_ns as f64 * 1e-3);
            tick.push(t.tick_ns as f64 * 1e-3);
            missed = t.missed_deadlines;
        }
        std::thread::sleep(session::telemetry::POLL);
    }
    (age, jitter, tick, missed)
}

fn foxglove_client(port: u16, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<u64> {
    use tungstenite::client::IntoClientRequest;
    std::thread::spawn(move || {
        let stream = TcpStream::connect(("127.0.0.1", port)).expect("foxglove server");
        stream
            .set_read_timeout(Some(Duration::from_millis(100)))
            .expect("timeout");
        let mut request = format!("ws://127.0.0.1:{port}/")
            .into_client_request()
            .expect("request");
        request.headers_mut().insert(
            "sec-websocket-protocol",
            tungstenite::http::HeaderValue::from_static("foxglove.sdk.v1"),
        );
        let (mut ws, _) = tungstenite::client(request, stream).expect("handshake");
        let mut subscribed = false;
        let mut messages = 0u64;
        let mut ids = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            match ws.read() {
                Ok(tungstenite::Message::Text(t)) => {
                    let v: Value = serde_json::from_str(t.as_str()).unwrap_or(Value::Null);
                    if v["op"] == "advertise" {
                        for c in v["channels"].as_array().into_iter().flatten() {
                            ids.push(c["id"].clone());
                        }
                    }
                }
                Ok(tungstenite::Message::Binary(_)) => messages += 1,
                _ => {}
            }
            if !subscribed && ids.len() >= 7 {
                let subs: Vec<Value> = ids
                    .iter()
                    .enumerate()
                    .map(|(i, id)| serde_json::json!({"id": i, "channelId": id}))
                    .collect();
                ws.send(tungstenite::Message::text(
                    serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string(),
                ))
                .expect("subscribe");
                subscribed = true;
            }
        }
        messages
    })
}

fn main() {
    let secs: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    session::rpc::quiet_iceoryx2_logs();
    let mut rig = Rig::new("latency");
    rig.start_plant(&[]);
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(1));

    let missed_at_start = rig.servoctl_json(&["status"])["missed_deadlines"]
        .as_u64()
        .unwrap_or(0);
    println!("phase 1: no bridge ({secs} s)");
    let (age0, jit0, tick0, missed0) = local_phase(&rig.ns, secs);

    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("port");
    let fox = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("port");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let args: Vec<String> = [
        "--namespace",
        &rig.ns,
        "--listen",
        &endpoint,
        "--no-multicast-scouting",
        "--foxglove",
        &format!("127.0.0.1:{fox}"),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let bridge = Proc::spawn("servod-bridge", &args);
    std::thread::sleep(Duration::from_secs(2));

    let mut config = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", "[]".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("connect/endpoints", format!("[\"{endpoint}\"]")),
    ] {
        config.insert_json5(k, &v).expect("config");
    }
    let session = zenoh::open(config).wait().expect("zenoh session");
    let zenoh_age = Arc::new(Mutex::new(Vec::<f64>::new()));
    let sink = zenoh_age.clone();
    let subscriber = session
        .declare_subscriber(format!("servod/{}/telemetry", rig.ns))
        .callback(move |s| {
            let now = bridge::feed::now_ns();
            if let Ok(v) = serde_json::from_slice::<Value>(&s.payload().to_bytes()) {
                if let Some(stamp) = v["stamp_ns"].as_u64() {
                    if let Ok(mut a) = sink.lock() {
                        a.push(now.saturating_sub(stamp) as f64 * 1e-3);
                    }
                }
            }
        })
        .wait()
        .expect("subscriber");
    let stop = Arc::new(AtomicBool::new(false));
    let fox_thread = foxglove_client(fox, stop.clone());
    std::thread::sleep(Duration::from_secs(1));
    zenoh_age.lock().expect("lock").clear();

    println!("phase 2: bridge running, Zenoh subscriber and Foxglove client attached ({secs} s)");
    let (age1, jit1, tick1, missed1) = local_phase(&rig.ns, secs);
    stop.store(true, Ordering::Relaxed);
    let fox_messages = fox_thread.join().unwrap_or(0);
    let zenoh_ages = zenoh_age.lock().expect("lock").clone();
    drop(subscriber);
    drop(session);
    let mut bridge = bridge;
    bridge.signal(libc::SIGTERM);
    let _ = bridge.wait_exit(Duration::from_secs(5));
    std::thread::sleep(Duration::from_secs(1));
    println!("phase 3: bridge stopped again ({secs} s)");
    let (_, jit2, tick2, missed2) = local_phase(&rig.ns, secs);
    let status = rig.servoctl_json(&["status"]);

    println!();
    println!("telemetry age, µs (receive − stamp_ns):");
    println!("  local iceoryx2, no bridge   {}", percentiles(age0));
    println!("  local iceoryx2, bridge on   {}", percentiles(age1));
    println!("  Zenoh via bridge, loopback  {}", percentiles(zenoh_ages));
    println!("loop wake jitter, µs:");
    println!("  1 no bridge                 {}", percentiles(jit0));
    println!("  2 bridge on                 {}", percentiles(jit1));
    println!("  3 no bridge                 {}", percentiles(jit2));
    println!("tick time (read, compute, publish), µs:");
    println!("  1 no bridge                 {}", percentiles(tick0));
    println!("  2 bridge on                 {}", percentiles(tick1));
    println!("  3 no bridge                 {}", percentiles(tick2));
    println!(
        "missed deadlines per phase: {} / {} / {}; Foxglove messages received: {}",
        missed0.saturating_sub(missed_at_start),
        missed1.saturating_sub(missed0),
        missed2.saturating_sub(missed1),
        fox_messages
    );
    println!(
        "servod: ticks {}, worst compute {} µs",
        status["ticks"], status["worst_compute_us"]
    );
}
