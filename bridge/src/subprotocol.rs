//! The Foxglove WebSocket subprotocol names, old and new.
//!
//! The protocol's specification, and the clients built on it (Lichtblick,
//! PlotJuggler's Foxglove client, `@foxglove/ws-protocol`'s
//! `FoxgloveClient`), offer `foxglove.websocket.v1`; the current Foxglove app
//! and SDK call the same messages `foxglove.sdk.v1` (inline schemas) and
//! `foxglove.sdk.v1.1` (a schema table). The SDK's server answers only the
//! new names (HTTP 400 otherwise), so the bridge listens in front of it: for
//! each connection it reads the HTTP upgrade request, renames an offered
//! `foxglove.websocket.v1` to `foxglove.sdk.v1` when no `foxglove.sdk.*` is
//! offered, forwards it to the SDK server on loopback, renames the chosen
//! protocol back in the response, then copies the bytes both ways untouched.

use anyhow::{Context, Result};
use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream, ToSocketAddrs};
use std::thread;

/// The specification's name (what Lichtblick and `@foxglove/ws-protocol` offer).
pub const LEGACY: &str = "foxglove.websocket.v1";
/// The Foxglove SDK's name of the same messages with inline schemas.
pub const SDK_V1: &str = "foxglove.sdk.v1";

/// Largest HTTP head read from either side, bytes.
const MAX_HEAD: usize = 16 * 1024;

/// Listens on `public` (host, port; port 0 = any) and forwards every
/// connection to the SDK server on `127.0.0.1:internal_port`. Returns the
/// port it listens on. The accept thread lives as long as the process.
pub fn front(public: (&str, u16), internal_port: u16) -> Result<u16> {
    let addr = public
        .to_socket_addrs()
        .with_context(|| format!("cannot resolve {}:{}", public.0, public.1))?
        .next()
        .with_context(|| format!("{} names no address", public.0))?;
    let listener = TcpListener::bind(addr).with_context(|| format!("cannot listen on {addr}"))?;
    let port = listener.local_addr()?.port();
    thread::Builder::new()
        .name("foxglove-front".into())
        .spawn(move || {
            for client in listener.incoming().flatten() {
                let _ = thread::Builder::new()
                    .name("foxglove-conn".into())
                    .spawn(move || {
                        if let Err(e) = relay(client, internal_port) {
                            tracing::debug!("foxglove connection ended: {e:#}");
                        }
                    });
            }
        })
        .context("cannot start the Foxglove listener thread")?;
    Ok(port)
}

/// Reads an HTTP head (up to the blank line); returns it and any bytes after it.
fn read_head(s: &mut TcpStream) -> Result<(Vec<u8>, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            return Ok((buf, rest));
        }
        anyhow::ensure!(
            buf.len() < MAX_HEAD,
            "HTTP head longer than {MAX_HEAD} bytes"
        );
        let n = s.read(&mut chunk)?;
        anyhow::ensure!(n > 0, "connection closed during the handshake");
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The offered subprotocols of a request head (every
/// `Sec-WebSocket-Protocol` line, comma-separated, trimmed).
pub fn offered(head: &str) -> Vec<String> {
    head.split("\r\n")
        .filter_map(|line| line.split_once(':'))
        .filter(|(name, _)| name.trim().eq_ignore_ascii_case("sec-websocket-protocol"))
        .flat_map(|(_, v)| v.split(',').map(|p| p.trim().to_string()))
        .filter(|p| !p.is_empty())
        .collect()
}

/// Rewrites the `Sec-WebSocket-Protocol` lines of a head to one line
/// carrying `value`.
fn set_protocol(head: &str, value: &str) -> String {
    let mut out = String::with_capacity(head.len() + 32);
    let mut written = false;
    for line in head.trim_end_matches("\r\n").split("\r\n") {
        let is_proto = line
            .split_once(':')
            .is_some_and(|(n, _)| n.trim().eq_ignore_ascii_case("sec-websocket-protocol"));
        if is_proto {
            if !written {
                out.push_str("Sec-WebSocket-Protocol: ");
                out.push_str(value);
                out.push_str("\r\n");
                written = true;
            }
        } else {
            out.push_str(line);
            out.push_str("\r\n");
        }
    }
    out.push_str("\r\n");
    out
}

/// Whether a client offering `offered` speaks only the legacy name.
pub fn legacy_only(offered: &[String]) -> bool {
    offered.iter().any(|p| p == LEGACY) && !offered.iter().any(|p| p.starts_with("foxglove.sdk."))
}

fn relay(mut client: TcpStream, internal_port: u16) -> Result<()> {
    let (head, rest) = read_head(&mut client)?;
    let head = String::from_utf8(head).context("the HTTP head is not UTF-8")?;
    let legacy = legacy_only(&offered(&head));
    let head = if legacy {
        set_protocol(&head, SDK_V1)
    } else {
        head
    };
    let mut server = TcpStream::connect(("127.0.0.1", internal_port))
        .context("cannot reach the Foxglove server")?;
    server.set_nodelay(true)?;
    client.set_nodelay(true)?;
    server.write_all(head.as_bytes())?;
    server.write_all(&rest)?;
    let (answer, rest) = read_head(&mut server)?;
    let answer = String::from_utf8(answer).context("the server's HTTP head is not UTF-8")?;
    let upgraded = answer.starts_with("HTTP/1.1 101");
    let answer = if legacy && upgraded {
        set_protocol(&answer, LEGACY)
    } else {
        answer
    };
    client.write_all(answer.as_bytes())?;
    client.write_all(&rest)?;
    let (mut c_in, mut s_out) = (client.try_clone()?, server.try_clone()?);
    let up = thread::Builder::new()
        .name("foxglove-up".into())
        .spawn(move || {
            let _ = std::io::copy(&mut c_in, &mut s_out);
            let _ = s_out.shutdown(Shutdown::Write);
        })?;
    let _ = std::io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = up.join();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQUEST: &str = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n\
        sec-websocket-protocol: foxglove.websocket.v1\r\nSec-WebSocket-Key: k\r\n\r\n";

    #[test]
    fn only_a_client_without_an_sdk_name_is_renamed() {
        assert!(legacy_only(&offered(REQUEST)), "the spec's name alone");
        let both = REQUEST.replace(LEGACY, "foxglove.websocket.v1, foxglove.sdk.v1");
        assert!(!legacy_only(&offered(&both)), "an SDK name is served as is");
        let none = REQUEST.replace(LEGACY, "chat");
        assert!(
            !legacy_only(&offered(&none)),
            "other protocols: the SDK answers 400"
        );
    }

    #[test]
    fn the_protocol_line_is_replaced_and_the_rest_kept() {
        let out = set_protocol(REQUEST, SDK_V1);
        assert_eq!(offered(&out), vec![SDK_V1.to_string()], "renamed");
        assert!(
            out.contains("Sec-WebSocket-Key: k\r\n"),
            "other headers kept: {out}"
        );
        assert!(
            out.ends_with("\r\n\r\n"),
            "the head still ends with a blank line"
        );
    }
}
