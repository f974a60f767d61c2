//! `servod-bridge --foxglove` serves the Foxglove protocol's own client:
//! npm's `@foxglove/ws-protocol` `FoxgloveClient` (0.8.0, pinned in
//! `bridge/tests/foxglove-client/package-lock.json`), offering its default
//! subprotocol `foxglove.websocket.v1` — the one Lichtblick and PlotJuggler
//! offer — connects, reads the advertisement, subscribes and decodes
//! servod's telemetry. The npm packages are installed by the test itself
//! (`npm ci`) into `target/foxglove-client`, once per lock file.

mod common;

use common::{free_port, lockstep_rig, Bridge};
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

/// The client's source directory in the repository.
fn source_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/foxglove-client")
}

/// `target/`, from this test's executable (`target/<profile>/deps/…`).
fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    exe.ancestors()
        .nth(3)
        .expect("target/<profile>/deps")
        .to_path_buf()
}

/// `target/foxglove-client` with the client and its npm packages, installed
/// by `npm ci` from the committed lock when missing or stale.
fn client_dir() -> PathBuf {
    let src = source_dir();
    let dir = target_dir().join("foxglove-client");
    std::fs::create_dir_all(&dir).expect("create target/foxglove-client");
    for f in ["package.json", "package-lock.json", "client.mjs"] {
        std::fs::copy(src.join(f), dir.join(f)).expect("copy the client");
    }
    let lock = std::fs::read(src.join("package-lock.json")).expect("lock file");
    let stamp = dir.join("node_modules/.servod-lock");
    if std::fs::read(&stamp).ok().as_ref() != Some(&lock) {
        let out = Command::new("npm")
            .args(["ci", "--no-audit", "--no-fund"])
            .current_dir(&dir)
            .output()
            .expect("npm (install Node.js and npm: apt-get install nodejs npm)");
        assert!(
            out.status.success(),
            "npm ci in {}: {}",
            dir.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::write(&stamp, &lock).expect("stamp the install");
    }
    dir
}

#[test]
fn foxglove_ws_protocols_client_with_its_default_subprotocol_decodes_servods_telemetry() {
    let dir = client_dir();
    let rig = lockstep_rig("br-fxws");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let _bridge = Bridge::start(&rig, &["--foxglove", &addr, "--rate", "100"]);
    let topic = servod_schemas::topics::topic::TELEMETRY;
    let out = Command::new("node")
        .args(["client.mjs", &port.to_string(), topic, "5", "20"])
        .current_dir(&dir)
        .output()
        .expect("node");
    assert!(
        out.status.success(),
        "the FoxgloveClient connects and receives {topic}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "the client prints one JSON line ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    });
    println!("foxglove-ws-protocol | {report}");
    assert_eq!(
        report["offered"], "foxglove.websocket.v1",
        "the client offered its default subprotocol, the specification's"
    );
    assert_eq!(
        report["subprotocol"], "foxglove.websocket.v1",
        "the bridge accepted it under that name"
    );
    assert!(
        report["server"]
            .as_str()
            .is_some_and(|s| s.contains(&rig.ns)),
        "serverInfo names the bridge and its namespace: {report}"
    );
    assert_eq!(report["encoding"], "json", "JSON messages");
    assert_eq!(report["messages"], 5, "five messages decoded");
    assert!(
        report["last"]["tick"].as_u64().is_some(),
        "a telemetry message carries its tick: {}",
        report["last"]
    );
}

#[test]
fn an_unknown_subprotocol_is_still_refused_and_the_sdk_names_still_served() {
    let rig = lockstep_rig("br-fxsp");
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let _bridge = Bridge::start(&rig, &["--foxglove", &addr]);
    let handshake = |protocols: &str| -> (u16, String) {
        use std::io::{Read, Write};
        let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).expect("connect");
        let req = format!(
            "GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n\
             Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
             Sec-WebSocket-Protocol: {protocols}\r\n\r\n"
        );
        s.write_all(req.as_bytes()).expect("send");
        s.set_read_timeout(Some(std::time::Duration::from_secs(5)))
            .expect("timeout");
        let mut buf = [0u8; 2048];
        let n = s.read(&mut buf).expect("an answer");
        let head = String::from_utf8_lossy(&buf[..n]).to_string();
        let code = head[9..12].parse().expect("a status code");
        let chosen = head
            .lines()
            .find_map(|l| {
                l.split_once(':')
                    .filter(|(k, _)| k.eq_ignore_ascii_case("sec-websocket-protocol"))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_default();
        (code, chosen)
    };
    assert_eq!(
        handshake("chat"),
        (400, String::new()),
        "an unknown protocol: 400"
    );
    for name in [
        "foxglove.sdk.v1",
        "foxglove.sdk.v1.1",
        "foxglove.websocket.v1",
    ] {
        assert_eq!(
            handshake(name),
            (101, name.to_string()),
            "{name} accepted as such"
        );
    }
    assert_eq!(
        handshake("foxglove.websocket.v1, foxglove.sdk.v1.1"),
        (101, "foxglove.sdk.v1.1".to_string()),
        "offered both: the newest SDK name"
    );
}
