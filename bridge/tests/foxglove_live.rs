//! The Foxglove live view seen by a WebSocket client speaking the Foxglove
//! protocol (`foxglove.sdk.v1`): every channel is advertised with a JSON
//! schema, and the messages carry the values `servoctl watch --json` shows
//! for the same tick.

mod common;

use common::{free_port, lockstep_rig, Bridge};
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

const TOPICS: [&str; 7] = [
    "/servod/error",
    "/servod/image_points",
    "/servod/joints",
    "/servod/weights",
    "/servod/lambda",
    "/servod/latency",
    "/servod/telemetry",
];

type Ws = WebSocket<TcpStream>;

fn connect(port: u16) -> Ws {
    let start = Instant::now();
    loop {
        let attempt = TcpStream::connect(("127.0.0.1", port))
            .map_err(|e| e.to_string())
            .and_then(|stream| {
                stream
                    .set_read_timeout(Some(Duration::from_millis(200)))
                    .map_err(|e| e.to_string())?;
                let mut request = format!("ws://127.0.0.1:{port}/")
                    .into_client_request()
                    .map_err(|e| e.to_string())?;
                request.headers_mut().insert(
                    "sec-websocket-protocol",
                    HeaderValue::from_static("foxglove.sdk.v1"),
                );
                tungstenite::client(request, stream)
                    .map(|(ws, _)| ws)
                    .map_err(|e| e.to_string())
            });
        match attempt {
            Ok(ws) => return ws,
            Err(e) => assert!(
                start.elapsed() < Duration::from_secs(10),
                "cannot connect to the Foxglove server on port {port}: {e}"
            ),
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The next message, `None` on the read timeout.
fn read(ws: &mut Ws) -> Option<Message> {
    match ws.read() {
        Ok(m) => Some(m),
        Err(tungstenite::Error::Io(e))
            if matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ) =>
        {
            None
        }
        Err(e) => panic!("WebSocket error: {e}"),
    }
}

#[test]
fn foxglove_channels_carry_the_values_servoctl_watch_shows() {
    let rig = lockstep_rig("br-fox");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let _bridge = Bridge::start(&rig, &["--foxglove", &addr, "--rate", "100"]);
    let mut ws = connect(port);

    // serverInfo, then one advertise per channel (or one for all).
    let mut channels: BTreeMap<String, Value> = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while channels.len() < TOPICS.len() {
        assert!(
            Instant::now() < deadline,
            "advertised only {:?}",
            channels.keys()
        );
        if let Some(Message::Text(text)) = read(&mut ws) {
            let v: Value = serde_json::from_str(text.as_str()).expect("JSON control message");
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().expect("channels") {
                    channels.insert(c["topic"].as_str().expect("topic").to_string(), c.clone());
                }
            }
        }
    }
    for topic in TOPICS {
        let c = &channels[topic];
        assert_eq!(c["encoding"], "json", "{topic}: JSON messages");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{topic}: JSON schema");
        let schema: Value = serde_json::from_str(c["schema"].as_str().expect("schema text"))
            .unwrap_or_else(|e| panic!("{topic}: schema is not JSON: {e}"));
        assert_eq!(schema["type"], "object", "{topic}: object schema");
        assert!(
            schema["properties"]["tick"].is_object(),
            "{topic}: messages carry the tick"
        );
    }
    let subscriptions: Vec<Value> = TOPICS
        .iter()
        .enumerate()
        .map(|(i, t)| json!({"id": i, "channelId": channels[*t]["id"]}))
        .collect();
    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": subscriptions}).to_string(),
    ))
    .expect("subscribe");

    // Meanwhile, the local reference: every sample as servoctl prints it.
    let mut watch = Command::new(tests::bin("servoctl"))
        .args([
            "--namespace",
            &rig.ns,
            "watch",
            "--json",
            "--count",
            "20000",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("servoctl watch");
    let stdout = watch.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut by_tick: HashMap<u64, Value> = HashMap::new();
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Ok(v) = serde_json::from_str::<Value>(&line) {
                if let Some(t) = v["tick"].as_u64() {
                    by_tick.insert(t, v);
                }
            }
        }
        by_tick
    });

    // Foxglove messages for 1.5 s: [op 0x01][subscription u32][log time u64][JSON].
    let mut received: Vec<Vec<Value>> = vec![Vec::new(); TOPICS.len()];
    let until = Instant::now() + Duration::from_millis(1500);
    while Instant::now() < until {
        if let Some(Message::Binary(data)) = read(&mut ws) {
            assert!(data.len() > 13 && data[0] == 1, "message data frame");
            let sub = u32::from_le_bytes(data[1..5].try_into().expect("4 bytes")) as usize;
            let log_time = u64::from_le_bytes(data[5..13].try_into().expect("8 bytes"));
            assert!(log_time > 0, "messages have a log time");
            let v: Value = serde_json::from_slice(&data[13..]).expect("JSON message");
            received[sub].push(v);
        }
    }
    let _ = watch.kill();
    let _ = watch.wait();
    let local = reader.join().expect("reader thread");
    assert!(
        local.len() > 100,
        "servoctl watch saw {} samples",
        local.len()
    );

    for (i, topic) in TOPICS.iter().enumerate() {
        let msgs = &received[i];
        assert!(
            msgs.len() >= 30,
            "{topic}: {} messages in 1.5 s at 100 Hz (150 expected)",
            msgs.len()
        );
        let mut matched = 0;
        for m in msgs {
            let tick = m["tick"].as_u64().expect("tick");
            let Some(w) = local.get(&tick) else { continue };
            matched += 1;
            let f = |k: &str| w[k].clone();
            match *topic {
                "/servod/error" => {
                    assert_eq!(m["error_norm"], f("error_norm"), "{topic} @ {tick}");
                    assert_eq!(m["error_px"], f("error_px"), "{topic} @ {tick}");
                }
                "/servod/image_points" => {
                    let uv = |k: &str| -> Value {
                        Value::Array(
                            w[k].as_array()
                                .expect("points")
                                .iter()
                                .map(|p| json!({"u": p[0], "v": p[1]}))
                                .collect(),
                        )
                    };
                    assert_eq!(m["current"], uv("points_px"), "{topic} @ {tick}");
                    assert_eq!(m["desired"], uv("desired_px"), "{topic} @ {tick}");
                }
                "/servod/joints" => {
                    assert_eq!(m["q_rad"], f("q_rad"), "{topic} @ {tick}");
                    assert_eq!(
                        m["limit_distance"],
                        f("joint_limit_distance"),
                        "{topic} @ {tick}"
                    );
                    let fr = m["fraction"].as_array().expect("fractions");
                    assert!(
                        fr.iter()
                            .all(|x| x.as_f64().is_some_and(|x| (0.0..=1.0).contains(&x))),
                        "{topic} @ {tick}: fractions of the range in [0, 1]: {m}"
                    );
                }
                "/servod/weights" => {
                    assert_eq!(m["weights"], f("weights"), "{topic} @ {tick}");
                    assert_eq!(m["active_constraints"], f("active_constraints"), "{topic}");
                    assert_eq!(m["alpha"], f("alpha"), "{topic} @ {tick}");
                }
                "/servod/lambda" => {
                    assert_eq!(m["lambda_per_s"], f("lambda_per_s"), "{topic} @ {tick}");
                    assert_eq!(m["scheme"], f("scheme"), "{topic} @ {tick}");
                }
                "/servod/latency" => {
                    let us = |k: &str| w[k].as_f64().expect("ns") * 1e-3;
                    let close = |a: &Value, b: f64| (a.as_f64().expect("µs") - b).abs() < 1e-9;
                    assert!(
                        close(&m["compute_us"], us("compute_ns")),
                        "{topic} @ {tick}"
                    );
                    assert!(close(&m["tick_us"], us("tick_ns")), "{topic} @ {tick}");
                    assert_eq!(m["missed_deadlines"], f("missed_deadlines"), "{topic}");
                    assert!(
                        m["bridge_age_us"].as_f64().is_some_and(|a| a >= 0.0),
                        "{topic}: the bridge's lag is measured: {m}"
                    );
                }
                _ => assert_eq!(m, w, "{topic} @ {tick}: the whole watch --json record"),
            }
        }
        assert!(
            matched >= 10,
            "{topic}: only {matched} of {} messages found in servoctl watch",
            msgs.len()
        );
    }
}
