//! The iceoryx2 side of `servoctl`: one node per process, the request-response
//! client of `<ns>/control` (and `<ns>/plant_control` for the demo), and the
//! error kinds `main` maps to exit codes.
//!
//! Every request carries a unique id; the answer is awaited until a deadline.
//! With no server connected the pending response reports 0 connections at
//! once, so "no daemon" fails fast instead of waiting for the deadline.

use anyhow::{anyhow, Context, Result};
use iceoryx2::port::client::Client;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::request_response::PortFactory as RequestResponseFactory;
use shm_types::services::qos;
use shm_types::{
    ControlRequest, ControlResponse, FixedText, ParamInfo, PlantRequest, PlantRequestCode,
    PlantResponse, RequestCode, ResponseCode, ServiceNames, StatusSnapshot,
};
use std::fmt;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How long a request waits for its response.
pub const RESPONSE_TIMEOUT: Duration = Duration::from_millis(1500);

/// Poll period while waiting for a response.
const POLL: Duration = Duration::from_micros(200);

/// Largest parameter count accepted from a daemon (guards `read_params`).
const MAX_PARAMS: u32 = 256;

/// A request that was refused: by servod (with its response code) or by
/// argument validation before anything was sent. Exit code 2.
#[derive(Debug, Clone, PartialEq)]
pub struct Refused {
    /// `None` when refused locally.
    pub code: Option<ResponseCode>,
    pub message: String,
}

impl Refused {
    /// A local refusal: the arguments are wrong, nothing was sent.
    pub fn local(message: impl Into<String>) -> Self {
        Self {
            code: None,
            message: message.into(),
        }
    }
}

impl fmt::Display for Refused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.code, self.message.is_empty()) {
            (Some(code), true) => write!(f, "servod refused the request ({code:?})"),
            _ => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for Refused {}

/// No process serves the service: the daemon (or plant) is not running. Exit code 1.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NotRunning {
    pub message: String,
}

impl NotRunning {
    /// The message for a missing servod on `ns`.
    pub fn servod(ns: &str) -> Self {
        Self {
            message: format!(
                "no servod on namespace {ns}: is it running? (start it with `servod --namespace {ns}`)"
            ),
        }
    }

    /// The message for a missing viper-sim on `ns`.
    pub fn plant(ns: &str) -> Self {
        Self {
            message: format!(
                "no viper-sim on namespace {ns}: is it running? (start it with `viper-sim --namespace {ns}`)"
            ),
        }
    }
}

impl fmt::Display for NotRunning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for NotRunning {}

/// Quiets iceoryx2 (errors only) unless `IOX2_LOG_LEVEL` says otherwise.
pub fn quiet_iceoryx2_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// One iceoryx2 node and the service names of a namespace.
pub struct Session {
    pub node: Node<ipc::Service>,
    pub names: ServiceNames,
    pub namespace: String,
}

impl Session {
    /// Opens a node for namespace `ns` (validated by `ServiceNames::new`).
    pub fn open(ns: &str) -> Result<Self> {
        let names = ServiceNames::new(ns).map_err(|e| Refused::local(e.to_string()))?;
        let node = shm_types::iox2_root::create_node()?;
        Ok(Self {
            node,
            names,
            namespace: ns.to_string(),
        })
    }

    /// Parses a service name of this namespace.
    pub fn service_name(&self, name: &str) -> Result<ServiceName> {
        ServiceName::new(name).map_err(|e| anyhow!("invalid service name {name:?}: {e:?}"))
    }

    /// The client of `<ns>/control`.
    pub fn control(&self) -> Result<ControlClient> {
        ControlClient::open(self)
    }
}

/// Unique request ids: process id in the high half, a counter in the low half.
fn next_id() -> u64 {
    static COUNTER: AtomicU64 = AtomicU64::new(1);
    (u64::from(std::process::id()) << 32) | (COUNTER.fetch_add(1, Ordering::Relaxed) & 0xffff_ffff)
}

/// Open errors that mean "the service exists with other settings": retry with `open()`.
fn is_qos_mismatch(e: RequestResponseOpenError) -> bool {
    use RequestResponseOpenError as E;
    matches!(
        e,
        E::DoesNotSupportRequestedAmountOfClientRequestLoans
            | E::DoesNotSupportRequestedAmountOfActiveRequestsPerClient
            | E::DoesNotSupportRequestedResponseBufferSize
            | E::DoesNotSupportRequestedAmountOfServers
            | E::DoesNotSupportRequestedAmountOfClients
            | E::DoesNotSupportRequestedAmountOfNodes
            | E::DoesNotSupportRequestedAmountOfBorrowedResponsesPerPendingResponse
            | E::IncompatibleOverflowBehaviorForRequests
            | E::IncompatibleOverflowBehaviorForResponses
            | E::IncompatibleBehaviorForFireAndForgetRequests
            | E::IncompatibleAttributes
    )
}

type ControlFactory = RequestResponseFactory<ipc::Service, ControlRequest, (), ControlResponse, ()>;

/// The request-response client of `<ns>/control`.
pub struct ControlClient {
    _service: ControlFactory,
    client: Client<ipc::Service, ControlRequest, (), ControlResponse, ()>,
    namespace: String,
}

impl ControlClient {
    /// Opens (or creates, with the shared `services::qos` settings) `<ns>/control`.
    pub fn open(session: &Session) -> Result<Self> {
        let name = session.service_name(&session.names.control)?;
        let builder = || {
            session
                .node
                .service_builder(&name)
                .request_response::<ControlRequest, ControlResponse>()
        };
        let service = match builder()
            .max_clients(qos::MAX_CLIENTS)
            .max_servers(qos::MAX_SERVERS)
            .max_nodes(qos::MAX_NODES)
            .open_or_create()
        {
            Ok(s) => s,
            Err(RequestResponseOpenOrCreateError::RequestResponseOpenError(e))
                if is_qos_mismatch(e) =>
            {
                builder()
                    .open()
                    .with_context(|| format!("cannot open {}", session.names.control))?
            }
            Err(e) => {
                return Err(e).with_context(|| format!("cannot open {}", session.names.control))
            }
        };
        let client = service
            .client_builder()
            .create()
            .map_err(|e| anyhow!("{e:?}"))
            .with_context(|| format!("cannot create a client of {}", session.names.control))?;
        Ok(Self {
            _service: service,
            client,
            namespace: session.namespace.clone(),
        })
    }

    /// Sends `request` with a fresh id and waits for its response until
    /// `timeout`. Returns the response whatever its code.
    pub fn call(&self, mut request: ControlRequest, timeout: Duration) -> Result<ControlResponse> {
        request.id = next_id();
        let deadline = Instant::now() + timeout;
        let pending = self
            .client
            .send_copy(request)
            .map_err(|e| anyhow!("{e:?}"))
            .context("cannot send the request")?;
        if pending.number_of_server_connections() == 0 {
            return Err(NotRunning::servod(&self.namespace).into());
        }
        loop {
            if let Some(response) = pending.receive().map_err(|e| anyhow!("{e:?}"))? {
                if response.id == request.id {
                    return Ok(*response);
                }
                continue;
            }
            if !pending.is_connected() {
                // The server may have answered just before dropping the request.
                if let Some(response) = pending.receive().map_err(|e| anyhow!("{e:?}"))? {
                    if response.id == request.id {
                        return Ok(*response);
                    }
                }
                return Err(anyhow!(
                    "servod on namespace {} dropped the request without answering",
                    self.namespace
                ));
            }
            if Instant::now() >= deadline {
                return Err(anyhow!(
                    "servod on namespace {} did not answer within {:.1} s",
                    self.namespace,
                    timeout.as_secs_f64()
                ));
            }
            std::thread::sleep(POLL);
        }
    }

    /// Sends `request` and turns any code but `Ok` into a `Refused` error.
    pub fn request(&self, request: ControlRequest) -> Result<ControlResponse> {
        let response = self.call(request, RESPONSE_TIMEOUT)?;
        check(&response)?;
        Ok(response)
    }

    /// `Status` → the daemon's snapshot.
    pub fn status(&self) -> Result<StatusSnapshot> {
        Ok(self
            .request(ControlRequest::new(RequestCode::Status))?
            .status)
    }

    /// Every parameter of `scheme` (empty: the current scheme), `GetParam` i = 0..count.
    pub fn params(&self, scheme: &str) -> Result<Vec<ParamInfo>> {
        read_params(scheme, |request| self.request(request))
    }
}

/// Every parameter of `scheme` (empty: the current scheme): `GetParam` for
/// i = 0..count, the count taken from the first answer. `request` sends one
/// request and refuses any code but `Ok`; it is a parameter because the
/// remote client (`servoctl --remote`) walks the list the same way over its
/// own transport.
pub fn read_params(
    scheme: &str,
    mut request: impl FnMut(ControlRequest) -> Result<ControlResponse>,
) -> Result<Vec<ParamInfo>> {
    let mut out = Vec::new();
    let mut count = 1;
    let mut index = 0;
    while index < count {
        let mut get = ControlRequest::new(RequestCode::GetParam);
        get.name = FixedText::new(scheme);
        get.index = index;
        let param = request(get)?.param;
        if index == 0 {
            count = param.count.min(MAX_PARAMS);
        }
        if param.count == 0 {
            break;
        }
        out.push(param);
        index += 1;
    }
    Ok(out)
}

/// `Ok` passes; any other code becomes `Refused` with the daemon's message.
pub fn check(response: &ControlResponse) -> Result<(), Refused> {
    match ResponseCode::try_from(response.code) {
        Ok(ResponseCode::Ok) => Ok(()),
        Ok(code) => Err(Refused {
            code: Some(code),
            message: response.message.to_string(),
        }),
        Err(e) => Err(Refused {
            code: None,
            message: format!("servod answered with an {e}"),
        }),
    }
}

/// Sends one request to the plant (`<ns>/plant_control`) and waits for the answer.
/// The plant owns that service's settings, so it is only opened.
pub fn plant_request(session: &Session, code: PlantRequestCode) -> Result<PlantResponse> {
    let name = session.service_name(&session.names.plant_control)?;
    let service = match session
        .node
        .service_builder(&name)
        .request_response::<PlantRequest, PlantResponse>()
        .open()
    {
        Ok(s) => s,
        Err(RequestResponseOpenError::DoesNotExist) => {
            return Err(NotRunning::plant(&session.namespace).into())
        }
        Err(e) => {
            return Err(e).with_context(|| format!("cannot open {}", session.names.plant_control))
        }
    };
    let client = service
        .client_builder()
        .create()
        .map_err(|e| anyhow!("{e:?}"))
        .context("cannot create a plant client")?;
    let request = PlantRequest {
        code: code.code(),
        id: next_id(),
        ..PlantRequest::default()
    };
    let pending = client.send_copy(request).map_err(|e| anyhow!("{e:?}"))?;
    if pending.number_of_server_connections() == 0 {
        return Err(NotRunning::plant(&session.namespace).into());
    }
    let deadline = Instant::now() + RESPONSE_TIMEOUT;
    loop {
        if let Some(response) = pending.receive().map_err(|e| anyhow!("{e:?}"))? {
            if response.id == request.id {
                return Ok(*response);
            }
            continue;
        }
        if Instant::now() >= deadline {
            return Err(anyhow!("viper-sim did not answer {code:?} in time"));
        }
        std::thread::sleep(POLL);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_ids_are_unique_and_carry_the_pid() {
        let a = next_id();
        let b = next_id();
        assert_ne!(a, b, "two requests must not share an id");
        assert_eq!(
            a >> 32,
            u64::from(std::process::id()),
            "high half is the pid"
        );
    }

    #[test]
    fn non_ok_codes_become_refusals_with_the_daemon_message() {
        let mut response = ControlResponse::default();
        assert!(check(&response).is_ok(), "code 0 is Ok");
        response.code = ResponseCode::UnknownScheme.code();
        response.message = FixedText::new("unknown scheme \"x\"; available: classic, gpm");
        let refused = check(&response).expect_err("UnknownScheme is a refusal");
        assert_eq!(refused.code, Some(ResponseCode::UnknownScheme), "code kept");
        assert_eq!(
            refused.to_string(),
            "unknown scheme \"x\"; available: classic, gpm",
            "the daemon's message is shown as is"
        );
        response.code = 99;
        assert!(check(&response).is_err(), "an unknown code is not Ok");
    }

    #[test]
    fn a_refusal_without_message_names_its_code() {
        let refused = Refused {
            code: Some(ResponseCode::OutOfRange),
            message: String::new(),
        };
        assert!(refused.to_string().contains("OutOfRange"), "got {refused}");
    }
}
