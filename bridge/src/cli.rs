//! Command line of `servod-bridge` (clap derive): the bridge itself, and the
//! `remote` transport helper that `servoctl --remote` runs.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

const MAIN_EXAMPLES: &str = "\
Examples:
  servod-bridge                                     read-only, Zenoh peer on tcp/[::]:7447
  servod-bridge --allow-control --token-file /etc/servod/token
  servod-bridge --namespace rig2 --rate 50 --foxglove 0.0.0.0:8765
  servod-bridge --config /etc/servod/servod.toml --foxglove 0.0.0.0:8765
  servod-bridge --foxglove 127.0.0.1:8765 --robot urdf:panda.urdf --base panda_link0 --tip panda_link8
  servod-bridge --mode client --connect tcp/router.lan:7447
  servod-bridge --zenoh-config zenoh.json5

  (on a laptop)  servoctl --remote tcp/robot.lan:7447 status

Key expressions (ns = --namespace):
  servod/<ns>/telemetry   decimated telemetry, `servoctl watch --json` records
  servod/<ns>/status      queryable: `servoctl status --json` + bridge counters
  servod/<ns>/control     queryable: control requests (JSON), read-only by default

Exit codes: 0 stopped by Ctrl-C / SIGTERM, 1 start-up error.";

/// Bridge a servod namespace to Zenoh and to the Foxglove WebSocket protocol.
#[derive(Debug, Parser)]
#[command(
    name = "servod-bridge",
    version,
    about,
    after_help = MAIN_EXAMPLES,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(flatten)]
    pub bridge: BridgeArgs,

    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands (none: run the bridge).
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Transport helper of `servoctl --remote`: JSON lines on stdin/stdout.
    #[command(after_help = REMOTE_HELP)]
    Remote(RemoteArgs),
}

const REMOTE_HELP: &str = "\
servoctl --remote ENDPOINT runs this helper and prints what it returns with its
own code, so the output is that of a local servoctl.

  control  reads one servod_schemas::wire::RequestJson per line on stdin and writes one
           line per request: {\"response\": {...}} or {\"error\": {\"message\": ...}}
  watch    writes one {\"telemetry\": <watch --json record>} line per sample

Examples:
  echo '{\"format_version\":1,\"request\":\"status\"}' | servod-bridge remote --connect tcp/robot.lan:7447 control
  servod-bridge remote --connect tcp/robot.lan:7447 --namespace rig2 watch";

/// Options of the bridge.
#[derive(Debug, Args)]
pub struct BridgeArgs {
    /// Namespace of the rig to bridge [default: the `namespace` of --config, else servod].
    #[arg(long)]
    pub namespace: Option<String>,

    /// servod's configuration file: the 3D view draws its robot, with its camera mount.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,

    /// The robot servod runs, as servod's --robot (viper850, …, urdf:FILE) [default: the model
    /// each joint sample names].
    #[arg(long, value_name = "SPEC")]
    pub robot: Option<String>,

    /// Base link of a urdf:FILE robot, as servod's --base.
    #[arg(long, value_name = "LINK")]
    pub base: Option<String>,

    /// Tip link of a urdf:FILE robot, as servod's --tip.
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,

    /// Telemetry rate towards Zenoh and Foxglove, samples per second of loop time.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub rate: f64,

    /// Accept control requests (switch, gain, target, set); without it the bridge is read-only.
    #[arg(long)]
    pub allow_control: bool,

    /// Control requests must carry the token in FILE (1 to 64 bytes, whitespace trimmed).
    #[arg(long, value_name = "FILE", requires = "allow_control")]
    pub token_file: Option<PathBuf>,

    /// Serve the Foxglove WebSocket protocol on HOST:PORT (e.g. 127.0.0.1:8765).
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<String>,

    /// Camera frames per second of `<ns>/image` on `/servod/camera/image` (0 = none).
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub image_rate: f64,

    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// Zenoh session settings: a config file, then flags on top of it.
#[derive(Debug, Clone, Args, Default)]
pub struct ZenohArgs {
    /// Zenoh configuration file (JSON5 or YAML); the flags below override it.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,

    /// Zenoh mode: peer (default) or client (through a router).
    #[arg(long, value_enum)]
    pub mode: Option<ZenohMode>,

    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,

    /// Endpoint to connect to, e.g. tcp/192.168.1.20:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,

    /// Do not look for other Zenoh nodes by UDP multicast.
    #[arg(long)]
    pub no_multicast_scouting: bool,
}

/// Zenoh node modes the bridge supports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ZenohMode {
    Peer,
    Client,
}

impl ZenohMode {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Peer => "peer",
            Self::Client => "client",
        }
    }
}

/// Options of `remote`.
#[derive(Debug, Args)]
pub struct RemoteArgs {
    /// Namespace of the rig behind the bridge.
    #[arg(long, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    pub namespace: String,

    /// Send the token in FILE with every control request.
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,

    /// How long to wait for the bridge (connection, first answer), s.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub timeout_s: f64,

    #[command(flatten)]
    pub zenoh: ZenohArgs,

    /// What to do: control (request lines) or watch (telemetry lines).
    #[arg(value_enum, value_name = "JOB")]
    pub job: RemoteMode,
}

/// The two jobs of the helper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RemoteMode {
    /// Request lines in, response lines out.
    Control,
    /// Telemetry lines out.
    Watch,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn a_token_file_needs_allow_control() {
        let r = Cli::try_parse_from(["servod-bridge", "--token-file", "t"]);
        assert!(r.is_err(), "--token-file alone must be refused");
        let cli = Cli::try_parse_from(["servod-bridge", "--allow-control", "--token-file", "t"])
            .expect("with --allow-control");
        assert!(cli.bridge.allow_control, "flag kept");
    }

    #[test]
    fn endpoints_repeat_and_the_remote_helper_takes_its_mode_last() {
        let cli = Cli::try_parse_from([
            "servod-bridge",
            "--listen",
            "tcp/127.0.0.1:7447",
            "--listen",
            "tcp/[::1]:7447",
        ])
        .expect("two listen endpoints");
        assert_eq!(cli.bridge.zenoh.listen.len(), 2, "both kept");
        let cli = Cli::try_parse_from([
            "servod-bridge",
            "remote",
            "--connect",
            "tcp/127.0.0.1:7447",
            "--namespace",
            "rig",
            "watch",
        ])
        .expect("remote");
        match cli.command {
            Some(Command::Remote(r)) => {
                assert_eq!(r.job, RemoteMode::Watch, "job");
                assert_eq!(r.zenoh.connect, ["tcp/127.0.0.1:7447"], "endpoint");
            }
            other => panic!("expected remote, got {other:?}"),
        }
    }
}
