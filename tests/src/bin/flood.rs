//! `flood NAMESPACE SECONDS`: a hostile control client for the tests. It
//! keeps as many status requests in flight on `<ns>/control` as iceoryx2
//! allows a client, and sends the next one the moment an answer arrives,
//! for SECONDS. It runs at the lowest CPU priority (nice 19) so that what a
//! test measures is the cost of the requests in servod, not the CPU time
//! fifteen busy processes take from it on a small machine.
//! Prints the number of answers received.

use iceoryx2::prelude::*;
use shm_types::services::qos;
use shm_types::{ControlRequest, ControlResponse, RequestCode, ServiceNames};
use std::time::{Duration, Instant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let ns = args.next().ok_or("usage: flood NAMESPACE SECONDS")?;
    let seconds: f64 = args
        .next()
        .ok_or("usage: flood NAMESPACE SECONDS")?
        .parse()?;
    // SAFETY: nice has no memory preconditions.
    unsafe { libc::nice(19) };
    set_log_level_from_env_or(LogLevel::Fatal);
    let names = ServiceNames::new(&ns)?;
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let name: ServiceName = names.control.as_str().try_into()?;
    let service = node
        .service_builder(&name)
        .request_response::<ControlRequest, ControlResponse>()
        .max_clients(qos::MAX_CLIENTS)
        .max_servers(qos::MAX_SERVERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()?;
    let client = service.client_builder().create()?;
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut pending = Vec::new();
    let mut answers = 0u64;
    while Instant::now() < end {
        // Fill every free slot: a send beyond the client's limit fails.
        while let Ok(p) = client.send_copy(ControlRequest::new(RequestCode::Status)) {
            pending.push(p);
        }
        pending.retain(|p| match p.receive() {
            Ok(Some(_)) => {
                answers += 1;
                false
            }
            Ok(None) => p.is_connected(),
            Err(_) => false,
        });
        std::thread::sleep(Duration::from_micros(50));
    }
    println!("{answers}");
    Ok(())
}
