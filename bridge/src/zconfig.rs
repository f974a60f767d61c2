//! The Zenoh configuration of a session: a file (`--zenoh-config`), or
//! Zenoh's defaults, with the command-line flags on top.
//!
//! Defaults differ by role. The bridge is found by others, so without a file
//! and without `--listen` it listens on `tcp/[::]:7447`. The remote helper
//! only connects: it listens nowhere, does not scout by multicast (it was
//! told where to go) and gives up when the endpoint does not answer within
//! its timeout instead of retrying for ever.

use crate::cli::ZenohArgs;
use anyhow::{anyhow, Context, Result};
use std::time::Duration;

/// Where the bridge listens when told nothing.
pub const DEFAULT_LISTEN: &str = "tcp/[::]:7447";

/// Which end of the link a session is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// `servod-bridge` on the robot's computer.
    Bridge,
    /// `servod-bridge remote`, run by `servoctl --remote`; connects within `timeout`.
    Remote { timeout: Duration },
}

fn insert(config: &mut zenoh::Config, key: &str, value: &str, flag: &str) -> Result<()> {
    config
        .insert_json5(key, value)
        .map_err(|e| anyhow!("{flag} {value}: {e}"))
}

fn endpoints(list: &[String]) -> String {
    serde_json::Value::from(list.to_vec()).to_string()
}

/// Builds the session configuration for `role` from `args`.
pub fn build(args: &ZenohArgs, role: Role) -> Result<zenoh::Config> {
    let mut config = match &args.zenoh_config {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow!("{e}"))
            .with_context(|| format!("--zenoh-config {}", path.display()))?,
        None => zenoh::Config::default(),
    };
    let from_file = args.zenoh_config.is_some();
    if let Some(mode) = args.mode {
        insert(
            &mut config,
            "mode",
            &format!("\"{}\"", mode.as_str()),
            "--mode",
        )?;
    }
    match role {
        Role::Bridge => {
            if !args.listen.is_empty() {
                insert(
                    &mut config,
                    "listen/endpoints",
                    &endpoints(&args.listen),
                    "--listen",
                )?;
            } else if !from_file && args.mode != Some(crate::cli::ZenohMode::Client) {
                insert(
                    &mut config,
                    "listen/endpoints",
                    &endpoints(&[DEFAULT_LISTEN.to_string()]),
                    "--listen",
                )?;
            }
        }
        Role::Remote { timeout } => {
            if args.connect.is_empty() && !from_file {
                return Err(anyhow!(
                    "no endpoint: pass --connect ENDPOINT (servoctl --remote ENDPOINT does)"
                ));
            }
            if !args.listen.is_empty() {
                insert(
                    &mut config,
                    "listen/endpoints",
                    &endpoints(&args.listen),
                    "--listen",
                )?;
            } else if !from_file {
                insert(&mut config, "listen/endpoints", "[]", "--listen")?;
            }
            if !from_file {
                insert(
                    &mut config,
                    "scouting/multicast/enabled",
                    "false",
                    "--no-multicast-scouting",
                )?;
                let ms = timeout.as_millis().min(i64::MAX as u128).to_string();
                insert(&mut config, "connect/timeout_ms", &ms, "--timeout-s")?;
                insert(&mut config, "connect/exit_on_failure", "true", "--connect")?;
            }
        }
    }
    if !args.connect.is_empty() {
        insert(
            &mut config,
            "connect/endpoints",
            &endpoints(&args.connect),
            "--connect",
        )?;
    }
    if args.no_multicast_scouting {
        insert(
            &mut config,
            "scouting/multicast/enabled",
            "false",
            "--no-multicast-scouting",
        )?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::ZenohMode;

    fn get(config: &zenoh::Config, key: &str) -> String {
        config.get_json(key).expect("key exists")
    }

    #[test]
    fn the_bridge_listens_on_7447_unless_told_otherwise() {
        let c = build(&ZenohArgs::default(), Role::Bridge).expect("config");
        assert!(
            get(&c, "listen/endpoints").contains("7447"),
            "default listen"
        );
        let args = ZenohArgs {
            listen: vec!["tcp/127.0.0.1:17447".into()],
            no_multicast_scouting: true,
            mode: Some(ZenohMode::Peer),
            ..ZenohArgs::default()
        };
        let c = build(&args, Role::Bridge).expect("config");
        assert!(
            get(&c, "listen/endpoints").contains("127.0.0.1:17447"),
            "flag wins: {}",
            get(&c, "listen/endpoints")
        );
        assert_eq!(
            get(&c, "scouting/multicast/enabled"),
            "false",
            "scouting off"
        );
        assert_eq!(get(&c, "mode"), "\"peer\"", "mode");
    }

    #[test]
    fn the_remote_helper_needs_an_endpoint_and_gives_up_in_time() {
        let role = Role::Remote {
            timeout: Duration::from_millis(2500),
        };
        let e = build(&ZenohArgs::default(), role).expect_err("no endpoint");
        assert!(e.to_string().contains("--connect"), "names the flag: {e}");
        let args = ZenohArgs {
            connect: vec!["tcp/127.0.0.1:17447".into()],
            ..ZenohArgs::default()
        };
        let c = build(&args, role).expect("config");
        assert_eq!(get(&c, "connect/timeout_ms"), "2500", "timeout");
        assert_eq!(
            get(&c, "connect/exit_on_failure"),
            "true",
            "no endless retry"
        );
        assert_eq!(
            get(&c, "scouting/multicast/enabled"),
            "false",
            "no scouting"
        );
    }

    #[test]
    fn a_malformed_endpoint_is_refused_naming_the_flag() {
        let args = ZenohArgs {
            connect: vec!["not an endpoint".into()],
            ..ZenohArgs::default()
        };
        match build(&args, Role::Bridge) {
            Err(e) => assert!(e.to_string().contains("--connect"), "names the flag: {e}"),
            Ok(c) => panic!(
                "accepted a malformed endpoint: {}",
                get(&c, "connect/endpoints")
            ),
        }
    }
}
