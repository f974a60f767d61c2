//! The Foxglove live view seen by a WebSocket client speaking the Foxglove
//! protocol (`foxglove.sdk.v1`): every channel is advertised with a JSON
//! schema the Foxglove / Lichtblick parser accepts, every channel's
//! messages decode and fit their schema, and they carry the values
//! `servoctl watch --json` shows for the same tick.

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

/// Every advertised topic.
fn topics() -> Vec<&'static str> {
    bridge::live::channel_specs()
        .iter()
        .map(|s| s.topic)
        .collect()
}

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

/// Reads serverInfo and the advertisements until every topic of `topics`
/// is advertised: the channel descriptions by topic.
fn advertised(ws: &mut Ws, topics: &[&str]) -> BTreeMap<String, Value> {
    let mut channels: BTreeMap<String, Value> = BTreeMap::new();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !topics.iter().all(|t| channels.contains_key(*t)) {
        assert!(
            Instant::now() < deadline,
            "advertised only {:?}",
            channels.keys()
        );
        if let Some(Message::Text(text)) = read(ws) {
            let v: Value = serde_json::from_str(text.as_str()).expect("JSON control message");
            if v["op"] == "advertise" {
                for c in v["channels"].as_array().expect("channels") {
                    channels.insert(c["topic"].as_str().expect("topic").to_string(), c.clone());
                }
            }
        }
    }
    channels
}

/// Subscribes to `topics`, subscription id = index in `topics`.
fn subscribe(ws: &mut Ws, channels: &BTreeMap<String, Value>, topics: &[&str]) {
    let subscriptions: Vec<Value> = topics
        .iter()
        .enumerate()
        .map(|(i, t)| json!({"id": i, "channelId": channels[*t]["id"]}))
        .collect();
    ws.send(Message::text(
        json!({"op": "subscribe", "subscriptions": subscriptions}).to_string(),
    ))
    .expect("subscribe");
}

/// The messages of each subscription for `time`:
/// [op 0x01][subscription u32][log time u64][JSON].
fn receive(ws: &mut Ws, n: usize, time: Duration) -> Vec<Vec<Value>> {
    let mut received: Vec<Vec<Value>> = vec![Vec::new(); n];
    let until = Instant::now() + time;
    while Instant::now() < until {
        if let Some(Message::Binary(data)) = read(ws) {
            assert!(data.len() > 13 && data[0] == 1, "message data frame");
            let sub = u32::from_le_bytes(data[1..5].try_into().expect("4 bytes")) as usize;
            let log_time = u64::from_le_bytes(data[5..13].try_into().expect("8 bytes"));
            assert!(log_time > 0, "messages have a log time");
            let v: Value = serde_json::from_slice(&data[13..]).expect("JSON message");
            received[sub].push(v);
        }
    }
    received
}

#[test]
fn foxglove_channels_carry_the_values_servoctl_watch_shows() {
    let rig = lockstep_rig("br-fox");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let _bridge = Bridge::start(&rig, &["--foxglove", &addr, "--rate", "100"]);
    let mut ws = connect(port);

    let topics = topics();
    let channels = advertised(&mut ws, &topics);
    let mut schemas: BTreeMap<&str, Value> = BTreeMap::new();
    for topic in &topics {
        let c = &channels[*topic];
        assert_eq!(c["encoding"], "json", "{topic}: JSON messages");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{topic}: JSON schema");
        let schema: Value = serde_json::from_str(c["schema"].as_str().expect("schema text"))
            .unwrap_or_else(|e| panic!("{topic}: schema is not JSON: {e}"));
        servod_schemas::rules::check(&schema)
            .unwrap_or_else(|e| panic!("{topic}: the viewer's parser refuses the schema: {e}"));
        schemas.insert(topic, schema);
    }
    subscribe(&mut ws, &channels, &topics);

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

    let received = receive(&mut ws, topics.len(), Duration::from_millis(1500));
    let _ = watch.kill();
    let _ = watch.wait();
    let local = reader.join().expect("reader thread");
    assert!(
        local.len() > 100,
        "servoctl watch saw {} samples",
        local.len()
    );

    for (i, topic) in topics.iter().enumerate() {
        let msgs = &received[i];
        assert!(
            msgs.len() >= 30,
            "{topic}: {} messages in 1.5 s at 100 Hz (150 expected)",
            msgs.len()
        );
        let props = schemas[topic]["properties"]
            .as_object()
            .expect("properties");
        for m in msgs {
            for k in m.as_object().expect("an object").keys() {
                assert!(
                    props.contains_key(k),
                    "{topic}: field {k} is not in the schema: {m}"
                );
            }
        }
        if msgs[0].get("tick").is_none() {
            // foxglove.* and decoded samples: checked against the kinematics
            // and the payloads in servod_schemas' tests.
            continue;
        }
        let mut matched = 0;
        for m in msgs {
            let tick = m["tick"].as_u64().expect("tick");
            let Some(w) = local.get(&tick) else { continue };
            matched += 1;
            let f = |k: &str| w.get(k).cloned().unwrap_or(Value::Null);
            let g = |k: &str| m.get(k).cloned().unwrap_or(Value::Null);
            match *topic {
                "/servod/error" => {
                    assert_eq!(g("error_norm"), f("error_norm"), "{topic} @ {tick}");
                    assert_eq!(g("error_px"), f("error_px"), "{topic} @ {tick}");
                }
                "/servod/image_points" => {
                    assert_eq!(m["current"], w["points_px"], "{topic} @ {tick}");
                    assert_eq!(m["desired"], w["desired_px"], "{topic} @ {tick}");
                }
                "/servod/joints" => {
                    // The topic carries the arm's joints only; watch prints
                    // every wire slot (zero beyond the arm's joints).
                    assert_eq!(
                        m["q_rad"],
                        first_of(&f("q_rad"), &m["q_rad"]),
                        "{topic} @ {tick}"
                    );
                    assert_eq!(
                        m["limit_distance"],
                        first_of(&f("joint_limit_distance"), &m["limit_distance"]),
                        "{topic} @ {tick}"
                    );
                    let fr = m["fraction"]
                        .as_array()
                        .expect("fractions once the limits are known");
                    assert!(
                        fr.iter()
                            .all(|x| x.as_f64().is_some_and(|x| (0.0..=1.0).contains(&x))),
                        "{topic} @ {tick}: fractions of the range in [0, 1]: {m}"
                    );
                }
                "/servod/weights" => {
                    assert_eq!(m["weights"], f("weights"), "{topic} @ {tick}");
                    assert_eq!(m["active_constraints"], f("active_constraints"), "{topic}");
                    assert_eq!(g("alpha"), f("alpha"), "{topic} @ {tick}");
                }
                "/servod/lambda" => {
                    assert_eq!(g("lambda_per_s"), f("lambda_per_s"), "{topic} @ {tick}");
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
                }
                "/servod/bridge" => assert!(
                    m["age_us"].as_f64().is_some_and(|a| a >= 0.0),
                    "{topic}: the bridge's lag is measured: {m}"
                ),
                "/servod/telemetry" => {
                    assert_eq!(m, w, "{topic} @ {tick}: the whole watch --json record")
                }
                _ => {}
            }
        }
        assert!(
            matched >= 10,
            "{topic}: only {matched} of {} messages found in servoctl watch",
            msgs.len()
        );
    }
    let tf = &received[topics.iter().position(|t| *t == "/servod/tf").expect("tf")];
    let frames = child_frames(&tf[0]);
    assert_eq!(
        frames,
        ["link1", "link2", "link3", "link4", "link5", "link6", "flange", "camera", "target"],
        "the arm's links, its camera and the target"
    );
}

/// The first entries of the array `all`, as many as `like` has.
fn first_of(all: &Value, like: &Value) -> Value {
    let n = like.as_array().map_or(0, Vec::len);
    match all.as_array() {
        Some(a) => Value::Array(a.iter().take(n).cloned().collect()),
        None => all.clone(),
    }
}

/// The Panda shipped in the repository, as servod's robot flags.
fn panda_flags() -> Vec<String> {
    let spec = format!(
        "urdf:{}/../robots/panda/panda.urdf",
        env!("CARGO_MANIFEST_DIR")
    );
    [
        "--robot",
        &spec,
        "--base",
        "panda_link0",
        "--tip",
        "panda_link8",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// The child frames of a `foxglove.FrameTransforms` message.
fn child_frames(tf: &Value) -> Vec<&str> {
    tf["transforms"]
        .as_array()
        .expect("transforms")
        .iter()
        .map(|t| t["child_frame_id"].as_str().expect("child"))
        .collect()
}

#[test]
fn the_live_3d_view_draws_the_urdf_panda_servod_runs_and_warns_when_not_told() {
    let flags = panda_flags();
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let mut rig = tests::Rig::new("br-panda");
    let mut plant = flags.clone();
    plant.extend(["--lockstep", "--q0", "0,-0.785,0,-2.356,0,1.571,0.785"]);
    rig.start_plant(&plant);
    let mut daemon = flags.clone();
    daemon.extend(["--lockstep", "--scheme", "classic"]);
    rig.start_daemon(&daemon);
    rig.wait_ready(Duration::from_secs(30));
    let wanted = ["/servod/tf", "/servod/scene"];

    // Told servod's robot (the same flags): the Panda's 7 links.
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let mut told = vec!["--foxglove", addr.as_str()];
    told.extend(&flags);
    let _bridge = Bridge::start(&rig, &told);
    let mut ws = connect(port);
    let channels = advertised(&mut ws, &wanted);
    subscribe(&mut ws, &channels, &wanted);
    let got = receive(&mut ws, wanted.len(), Duration::from_millis(1000));
    let tf = got[0].last().expect("/servod/tf messages");
    assert_eq!(
        child_frames(tf),
        [
            "link1", "link2", "link3", "link4", "link5", "link6", "link7", "flange", "camera",
            "target"
        ],
        "the Panda's seven links, its camera and the target"
    );
    let scene = got[1].last().expect("/servod/scene messages");
    let bodies: Vec<&str> = scene["entities"]
        .as_array()
        .expect("entities")
        .iter()
        .filter_map(|e| e["id"].as_str())
        .filter(|id| id.starts_with("link"))
        .collect();
    assert_eq!(bodies.len(), 8, "one body per Panda link: {bodies:?}");

    // Not told: no arm (never a Viper's) and a warning that says what to do.
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let mut blind = Bridge::start(&rig, &["--foxglove", &addr]);
    let mut ws = connect(port);
    let channels = advertised(&mut ws, &wanted);
    subscribe(&mut ws, &channels, &wanted);
    let got = receive(&mut ws, wanted.len(), Duration::from_millis(1000));
    assert!(
        got[0].is_empty(),
        "no frames for an arm the bridge does not know"
    );
    assert!(!got[1].is_empty(), "the scene still comes (without an arm)");
    blind.proc.signal(libc::SIGTERM);
    blind.proc.wait_exit(Duration::from_secs(10));
    let stderr = blind.proc.stderr();
    assert!(
        stderr.contains("URDF robot") && stderr.contains("--config"),
        "the bridge warns and says how to fix it: {stderr}"
    );
}
