//! `servod-bridge`: a servod namespace seen from other machines.
//!
//! The bridge is one more client of a namespace on the robot's computer: it
//! subscribes to `<ns>/telemetry` and calls `<ns>/control` over iceoryx2
//! exactly as `servoctl` does (through the `client` library), in its own
//! process, so the 1 kHz loop never waits for it. Outwards it speaks
//!
//! - Zenoh (`zenoh` 1.x): telemetry decimated to `--rate` under
//!   `servod/<ns>/telemetry`, a status queryable `servod/<ns>/status` and a
//!   control queryable `servod/<ns>/control` (read-only unless
//!   `--allow-control`, token-checked with `--token-file`);
//! - the Foxglove WebSocket protocol (`foxglove` crate) with one JSON channel
//!   per quantity worth plotting (`live`), and the camera frames of
//!   `<ns>/image` as `foxglove.RawImage` on `/servod/camera/image` (`camera`).
//!
//! `servod-bridge remote` is the other end: the transport helper that
//! `servoctl --remote ENDPOINT` runs, so servoctl itself never links Zenoh.
//!
//! Modules: `keys` (key expressions), `access` (who may steer), `arm` (the
//! robot and eMc of the 3D view, from servod's configuration), `zconfig`
//! (Zenoh configuration from a file and flags), `feed` (the iceoryx2 side),
//! `serve` (the Zenoh side), `live` (Foxglove channels and schemas),
//! `remote` (the servoctl helper), `cli` (command line).

pub mod access;
pub mod arm;
pub mod camera;
pub mod cli;
pub mod feed;
pub mod keys;
pub mod live;
pub mod remote;
pub mod serve;
pub mod subprotocol;
pub mod zconfig;
