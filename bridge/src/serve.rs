//! The Zenoh side of the bridge and the threads that run it.
//!
//! - feed (the calling thread): iceoryx2 telemetry → bounded hand-off (`feed`);
//! - publisher: hand-off → `servod/<ns>/telemetry` (JSON record of
//!   `servoctl watch --json`, congestion control *drop*) and the Foxglove
//!   channels (`live`);
//! - control: the queryables `servod/<ns>/control` and `servod/<ns>/status`,
//!   answered through one iceoryx2 client of `<ns>/control`. Zenoh's
//!   callbacks only enqueue the query (never block Zenoh's threads); a
//!   full queue is answered "busy" at once.
//!
//! Control requests pass the `access` policy first; refusals are answered
//! with code `refused` and a message that says why and how to fix it.

use crate::access::Access;
use crate::arm::ViewModel;
use crate::feed::{self, Counters, CountersSnapshot, Sample};
use crate::keys::Keys;
use crate::live::Live;
use anyhow::{anyhow, Result};
use serde::Serialize;
use servod_schemas::status::StatusReport;
use servod_schemas::wire::{self, RemoteError, RequestJson, ResponseJson};
use session::rpc::{ControlClient, Session, RESPONSE_TIMEOUT};
use shm_types::{ControlRequest, FixedText, ResponseCode};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::Duration;
use zenoh::bytes::Encoding;
use zenoh::qos::CongestionControl;
use zenoh::query::Query;
use zenoh::Wait;

/// Queries waiting for the control thread before new ones are answered "busy".
const QUERY_QUEUE: usize = 64;

/// How often blocked threads look at the stop flag.
const STOP_POLL: Duration = Duration::from_millis(100);

/// What the bridge was started with.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    pub namespace: String,
    pub rate_hz: f64,
    pub access: Access,
    /// `host:port` of the Foxglove server, if any.
    pub foxglove: Option<String>,
    /// The arm and camera mount its 3D view draws.
    pub view: Arc<ViewModel>,
    /// Camera frames per second on `/servod/camera/image` (0 = none).
    pub image_rate_hz: f64,
}

/// The bridge's part of a status reply.
#[derive(Debug, Clone, Serialize)]
pub struct BridgeInfo {
    pub namespace: String,
    pub rate_hz: f64,
    pub allow_control: bool,
    pub token_required: bool,
    pub foxglove: Option<String>,
    pub counters: CountersSnapshot,
}

/// Reply of `servod/<ns>/status`: `servoctl status --json` plus `bridge`.
#[derive(Debug, Clone, Serialize)]
pub struct StatusReply {
    #[serde(flatten)]
    pub status: StatusReport,
    pub bridge: BridgeInfo,
}

enum Incoming {
    Control(Query),
    Status(Query),
}

fn json_bytes<T: Serialize>(value: &T) -> Vec<u8> {
    // Our reply types are plain data: serialization cannot fail.
    serde_json::to_vec(value).unwrap_or_default()
}

fn reply_json(query: &Query, body: Vec<u8>) {
    if let Err(e) = query
        .reply(query.key_expr().clone(), body)
        .encoding(Encoding::APPLICATION_JSON)
        .wait()
    {
        tracing::warn!("cannot reply to {}: {e}", query.key_expr());
    }
}

fn reply_error(query: &Query, message: String) {
    let body = json_bytes(&RemoteError { message });
    if let Err(e) = query
        .reply_err(body)
        .encoding(Encoding::APPLICATION_JSON)
        .wait()
    {
        tracing::warn!("cannot reply to {}: {e}", query.key_expr());
    }
}

/// Runs the bridge until `stop` is set.
pub fn run(
    config: &BridgeConfig,
    zenoh_config: zenoh::Config,
    stop: Arc<AtomicBool>,
) -> Result<CountersSnapshot> {
    let keys = Keys::new(&config.namespace)?;
    let counters = Arc::new(Counters::default());
    let live = match &config.foxglove {
        Some(addr) => {
            let live = Live::start(addr, &config.namespace, config.view.clone())?;
            tracing::info!("Foxglove WebSocket server on port {}", live.port);
            if config.image_rate_hz > 0.0 {
                crate::camera::spawn_image_feed(
                    config.namespace.clone(),
                    live.image.clone(),
                    config.image_rate_hz,
                    stop.clone(),
                )?;
            }
            Some(live)
        }
        None => None,
    };
    let session = zenoh::open(zenoh_config)
        .wait()
        .map_err(|e| anyhow!("cannot open the Zenoh session: {e}"))?;
    let publisher = session
        .declare_publisher(keys.telemetry.clone())
        .encoding(Encoding::APPLICATION_JSON)
        .congestion_control(CongestionControl::Drop)
        .wait()
        .map_err(|e| anyhow!("cannot declare the publisher {}: {e}", keys.telemetry))?;

    let (query_tx, query_rx) = sync_channel::<Incoming>(QUERY_QUEUE);
    let enqueue = |tx: SyncSender<Incoming>, wrap: fn(Query) -> Incoming| {
        move |q: Query| {
            if let Err(TrySendError::Full(Incoming::Control(q) | Incoming::Status(q))) =
                tx.try_send(wrap(q))
            {
                reply_error(&q, "servod-bridge is busy: try again".into());
            }
        }
    };
    let _control_queryable = session
        .declare_queryable(keys.control.clone())
        .callback(enqueue(query_tx.clone(), Incoming::Control))
        .wait()
        .map_err(|e| anyhow!("cannot declare the queryable {}: {e}", keys.control))?;
    let _status_queryable = session
        .declare_queryable(keys.status.clone())
        .callback(enqueue(query_tx, Incoming::Status))
        .wait()
        .map_err(|e| anyhow!("cannot declare the queryable {}: {e}", keys.status))?;

    let control_thread = {
        let (config, counters, stop) = (config.clone(), counters.clone(), stop.clone());
        std::thread::Builder::new()
            .name("control".into())
            .spawn(move || serve_queries(&config, query_rx, &counters, &stop))?
    };
    let (sample_tx, sample_rx) = sync_channel::<Sample>(feed::HANDOFF_DEPTH);
    let publisher_thread = {
        let counters = counters.clone();
        std::thread::Builder::new()
            .name("publisher".into())
            .spawn(move || {
                while let Ok(s) = sample_rx.recv() {
                    match publisher.put(wire::telemetry_to_json(&s.telemetry)).wait() {
                        Ok(()) => counters.published.fetch_add(1, Ordering::Relaxed),
                        Err(_) => counters.publish_errors.fetch_add(1, Ordering::Relaxed),
                    };
                    if let Some(live) = &live {
                        live.log(&s, &counters.snapshot());
                    }
                }
            })?
    };
    tracing::info!(
        "bridging namespace {} (telemetry {} Hz, control {})",
        config.namespace,
        config.rate_hz,
        match (&config.access.allow_control, &config.access.token) {
            (false, _) => "refused: read-only",
            (true, None) => "allowed",
            (true, Some(_)) => "allowed with token",
        }
    );
    let fed = feed::run(
        &config.namespace,
        config.rate_hz,
        sample_tx,
        counters.clone(),
        &stop,
    );
    stop.store(true, Ordering::Relaxed);
    let _ = publisher_thread.join();
    let _ = control_thread.join();
    fed?;
    Ok(counters.snapshot())
}

/// The control thread: answers queued queries until `stop`.
fn serve_queries(
    config: &BridgeConfig,
    queries: Receiver<Incoming>,
    counters: &Counters,
    stop: &AtomicBool,
) {
    let mut control = Control::new(&config.namespace);
    while !stop.load(Ordering::Relaxed) {
        match queries.recv_timeout(STOP_POLL) {
            Ok(Incoming::Control(q)) => {
                counters.control_requests.fetch_add(1, Ordering::Relaxed);
                let answer = control.answer(config, q.payload().map(|p| p.to_bytes()).as_deref());
                if matches!(answer, Answer::Response(ref r) if r.code == wire::response_name(ResponseCode::Refused))
                {
                    counters.control_refused.fetch_add(1, Ordering::Relaxed);
                }
                match answer {
                    Answer::Response(r) => reply_json(&q, json_bytes(&r)),
                    Answer::Error(message) => reply_error(&q, message),
                }
            }
            Ok(Incoming::Status(q)) => match control.status(config, counters.snapshot()) {
                Ok(reply) => reply_json(&q, json_bytes(&reply)),
                Err(e) => reply_error(
                    &q,
                    format!("servod-bridge for namespace {}: {e:#}", config.namespace),
                ),
            },
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
}

/// How a control query is answered.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// A response (ok, or refused with a message).
    Response(Box<ResponseJson>),
    /// No response could be had (no servod, transport error).
    Error(String),
}

/// The iceoryx2 client of `<ns>/control`, opened on first use.
struct Control {
    namespace: String,
    session: Option<Session>,
    client: Option<ControlClient>,
}

impl Control {
    fn new(namespace: &str) -> Self {
        Self {
            namespace: namespace.to_string(),
            session: None,
            client: None,
        }
    }

    fn client(&mut self) -> Result<&ControlClient> {
        if self.session.is_none() {
            self.session = Some(Session::open(&self.namespace)?);
        }
        if self.client.is_none() {
            let session = self
                .session
                .as_ref()
                .ok_or_else(|| anyhow!("no iceoryx2 session"))?;
            self.client = Some(session.control()?);
        }
        self.client
            .as_ref()
            .ok_or_else(|| anyhow!("no control client"))
    }

    fn call(&mut self, request: ControlRequest) -> Result<shm_types::ControlResponse> {
        let result = self.client()?.call(request, RESPONSE_TIMEOUT);
        if result.is_err() {
            // Reopen next time: the daemon may have restarted.
            self.client = None;
        }
        result
    }

    fn answer(&mut self, config: &BridgeConfig, payload: Option<&[u8]>) -> Answer {
        decide(config, payload, |request| self.call(request))
    }

    fn status(&mut self, config: &BridgeConfig, counters: CountersSnapshot) -> Result<StatusReply> {
        let response = self.call(ControlRequest::new(shm_types::RequestCode::Status))?;
        session::rpc::check(&response)?;
        Ok(StatusReply {
            status: StatusReport::new(&config.namespace, &response.status),
            bridge: BridgeInfo {
                namespace: config.namespace.clone(),
                rate_hz: config.rate_hz,
                allow_control: config.access.allow_control,
                token_required: config.access.token.is_some(),
                foxglove: config.foxglove.clone(),
                counters,
            },
        })
    }
}

/// Parses a control query, applies the access policy, forwards what passes
/// with `call` (token removed) and turns the daemon's answer into JSON with
/// the caller's id.
pub fn decide(
    config: &BridgeConfig,
    payload: Option<&[u8]>,
    call: impl FnOnce(ControlRequest) -> Result<shm_types::ControlResponse>,
) -> Answer {
    let malformed = |id: u64, why: String| {
        Answer::Response(Box::new(ResponseJson::refusal(
            id,
            ResponseCode::Malformed,
            &format!("malformed control request: {why}"),
        )))
    };
    let Some(payload) = payload else {
        return malformed(0, "no payload (send a JSON request)".into());
    };
    let json: RequestJson = match serde_json::from_slice(payload) {
        Ok(j) => j,
        Err(e) => return malformed(0, e.to_string()),
    };
    let mut request = match json.to_request() {
        Ok(r) => r,
        Err(e) => return malformed(json.id, e.to_string()),
    };
    let code = match request.kind() {
        Ok(c) => c,
        Err(e) => return malformed(json.id, e.to_string()),
    };
    if let Err(message) = config.access.check(code, &json.token, &config.namespace) {
        tracing::info!(
            "refused a `{}` request: {message}",
            crate::access::command_name(code)
        );
        return Answer::Response(Box::new(ResponseJson::refusal(
            json.id,
            ResponseCode::Refused,
            &message,
        )));
    }
    request.token = FixedText::default();
    match call(request) {
        Ok(mut response) => {
            response.id = json.id;
            if crate::access::mutates(code) {
                tracing::info!(
                    "forwarded a `{}` request: {}",
                    crate::access::command_name(code),
                    response.message
                );
            }
            match ResponseJson::from_response(&response) {
                Ok(r) => Answer::Response(Box::new(r)),
                Err(e) => Answer::Error(format!("servod answered something unreadable: {e}")),
            }
        }
        Err(e) => Answer::Error(format!(
            "servod-bridge for namespace {}: {e:#}",
            config.namespace
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{ControlResponse, RequestCode, FORMAT_VERSION};
    use std::cell::Cell;

    fn config(access: Access) -> BridgeConfig {
        BridgeConfig {
            namespace: "rig".into(),
            rate_hz: 100.0,
            access,
            foxglove: None,
            view: Arc::default(),
            image_rate_hz: 0.0,
        }
    }

    fn request(code: RequestCode, token: &str) -> Vec<u8> {
        let mut r = ControlRequest::new(code);
        r.id = 77;
        r.name = FixedText::new("gpm");
        r.token = FixedText::new(token);
        serde_json::to_vec(&RequestJson::from_request(&r).expect("json")).expect("bytes")
    }

    fn ok_daemon(request: ControlRequest) -> Result<ControlResponse> {
        assert_eq!(request.token.len, 0, "the token never reaches servod");
        Ok(ControlResponse {
            id: 12345,
            applied_tick: 9,
            message: FixedText::new("switched"),
            ..ControlResponse::default()
        })
    }

    #[test]
    fn a_read_only_bridge_refuses_switch_without_calling_servod() {
        let called = Cell::new(false);
        let a = decide(
            &config(Access::read_only()),
            Some(&request(RequestCode::Switch, "")),
            |_| {
                called.set(true);
                ok_daemon(ControlRequest::default())
            },
        );
        assert!(!called.get(), "servod must not see a refused request");
        match a {
            Answer::Response(r) => {
                assert_eq!(r.code, "refused", "code");
                assert_eq!(r.id, 77, "caller's id");
                assert!(r.message.contains("read-only"), "{}", r.message);
            }
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn an_allowed_request_is_forwarded_and_answered_with_the_callers_id() {
        let a = decide(
            &config(Access {
                allow_control: true,
                token: Some("t".into()),
            }),
            Some(&request(RequestCode::Switch, "t")),
            ok_daemon,
        );
        match a {
            Answer::Response(r) => {
                assert_eq!(r.code, "ok", "code");
                assert_eq!(r.id, 77, "the caller's id, not the bridge's");
                assert_eq!(r.applied_tick, 9, "servod's answer");
            }
            other => panic!("expected ok, got {other:?}"),
        }
    }

    #[test]
    fn status_passes_a_read_only_bridge_and_daemon_errors_become_errors() {
        let a = decide(
            &config(Access::read_only()),
            Some(&request(RequestCode::Status, "")),
            |_| Err(anyhow!("no servod on namespace rig")),
        );
        assert_eq!(
            a,
            Answer::Error("servod-bridge for namespace rig: no servod on namespace rig".into()),
            "the daemon's error, with who reports it"
        );
    }

    #[test]
    fn garbage_is_answered_as_malformed() {
        for payload in [
            None,
            Some(&b"{not json"[..]),
            Some(&br#"{"format_version": 1, "request": "reboot"}"#[..]),
        ] {
            match decide(&config(Access::read_only()), payload, ok_daemon) {
                Answer::Response(r) => {
                    assert_eq!(r.code, "malformed", "{payload:?}");
                    assert_eq!(r.format_version, FORMAT_VERSION, "versioned");
                    assert!(
                        r.message.starts_with("malformed control request"),
                        "{}",
                        r.message
                    );
                }
                other => panic!("{payload:?}: expected malformed, got {other:?}"),
            }
        }
    }
}
