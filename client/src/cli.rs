//! Command-line types of `servoctl` (clap derive). The `///` comments are the
//! `--help` text; examples live in `after_help`. Nothing here talks to a daemon.

use clap::{Args, Parser, Subcommand};
use client::binaries::PairBinaries;
use std::path::PathBuf;

const MAIN_EXAMPLES: &str = "\
Examples:
  servoctl status
  servoctl --namespace rig2 status --json
  servoctl switch gpm
  servoctl gain 0.8
  servoctl target --translation 0 0 0.5 --thetau-deg 0 0 10
  servoctl params fusion
  servoctl set fusion.rho 0.15
  servoctl watch --rate 2
  servoctl demo --scheme weighted --json
  servoctl --remote tcp/robot.lan:7447 status

Exit codes:
  0  success (demo: converged)
  1  no daemon / plant, transport or I/O error
  2  request refused (by servod, or invalid arguments)
  3  demo ran but did not converge before --timeout-s
  130 interrupted (Ctrl-C)";

/// Control and inspect a running servod visual-servoing daemon.
#[derive(Debug, Parser)]
#[command(name = "servoctl", version, about, after_help = MAIN_EXAMPLES)]
pub struct Cli {
    /// Namespace of the rig: prefix of every service name (`<ns>/control`, ...).
    #[arg(long, global = true, default_value = shm_types::services::DEFAULT_NAMESPACE)]
    pub namespace: String,

    /// Print machine-readable JSON on stdout instead of text.
    #[arg(long, global = true)]
    pub json: bool,

    /// Talk to a servod-bridge over Zenoh at ENDPOINT (e.g. tcp/robot.lan:7447) instead of locally.
    #[arg(long, global = true, value_name = "ENDPOINT")]
    pub remote: Option<String>,

    /// With --remote: send the access token in FILE with control requests.
    #[arg(long, global = true, value_name = "FILE", requires = "remote")]
    pub token_file: Option<PathBuf>,

    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
// Parsed once per run: the size of `Demo`'s options costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Show the daemon state: scheme, faults, ticks, deadlines, gain, error.
    #[command(after_help = "Examples:\n  servoctl status\n  servoctl status --json")]
    Status,

    /// Switch the control scheme (bumpless, at a tick boundary).
    #[command(after_help = "Examples:\n  servoctl switch classic\n  servoctl switch fusion")]
    Switch {
        /// Scheme name: classic, gpm, directional, fusion, weighted, hold, ...
        scheme: String,
    },

    /// Set the gain λ of the current scheme (1/s).
    #[command(after_help = "Examples:\n  servoctl gain 0.5")]
    Gain {
        /// λ in 1/s.
        #[arg(allow_negative_numbers = true)]
        lambda: f64,
    },

    /// Set the desired pose of the target in the camera frame (c*Mo).
    #[command(
        after_help = "Examples:\n  servoctl target --translation 0 0 0.5\n  servoctl target --translation 0.05 0 0.6 --thetau-deg 0 0 30"
    )]
    Target {
        /// Translation t_x t_y t_z in metres.
        #[arg(long, num_args = 3, value_names = ["X", "Y", "Z"], allow_negative_numbers = true, required = true)]
        translation: Vec<f64>,
        /// Rotation θu (axis × angle) in degrees; sent in radians.
        #[arg(long, num_args = 3, value_names = ["RX", "RY", "RZ"], allow_negative_numbers = true, default_values_t = [0.0, 0.0, 0.0])]
        thetau_deg: Vec<f64>,
    },

    /// List the parameters of a scheme: value, default, unit, range, help.
    #[command(after_help = "Examples:\n  servoctl params\n  servoctl params gpm --json")]
    Params {
        /// Scheme name (default: the current scheme).
        scheme: Option<String>,
    },

    /// Set one scheme parameter ("scheme.param"); a non-number sets a choice.
    #[command(
        after_help = "Examples:\n  servoctl set classic.lambda 0.7\n  servoctl set classic.interaction desired"
    )]
    Set {
        /// Parameter as scheme.param, e.g. fusion.rho.
        param: String,
        /// A number (in the parameter's unit) or the name of a choice.
        #[arg(allow_hyphen_values = true)]
        value: String,
    },

    /// Stream telemetry: one line per sample (decimated), or JSON lines.
    #[command(
        after_help = "Examples:\n  servoctl watch\n  servoctl watch --rate 50 --count 100\n  servoctl watch --json --count 1000 > run.jsonl"
    )]
    Watch(WatchArgs),

    /// Print the latest joint state published by the plant.
    #[command(after_help = "Examples:\n  servoctl joints\n  servoctl joints --json")]
    Joints,

    /// Ask the plant (its `plant_control` service): its state, or enable,
    /// stop, emergency-stop. A plant that starts stopped (a real arm) needs
    /// `enable` before servod's commands move it.
    #[command(
        after_help = "Examples:\n  servoctl plant status\n  servoctl plant enable\n  servoctl plant estop --json\n\nExit codes: 0 done, 1 no plant, 2 refused by the plant."
    )]
    Plant {
        /// What to ask.
        action: PlantAction,
    },

    /// Print a shell completion script.
    #[command(
        after_help = "Examples:\n  servoctl completions bash > /etc/bash_completion.d/servoctl"
    )]
    Completions {
        /// Target shell.
        shell: clap_complete::Shell,
    },

    /// Start viper-sim and servod on a private namespace, servo to a target, report.
    #[command(
        after_help = "Examples:\n  servoctl demo\n  servoctl demo --scheme gpm --timeout-s 30\n  servoctl demo --target 0 0 0.6 0 0 20 --json\n\nExit codes: 0 converged, 3 not converged, 1 start-up or I/O error, 2 refused."
    )]
    Demo(DemoArgs),

    /// Measure the real-time loop: end-to-end latency, tick times, jitter, rate, baselines.
    ///
    /// Run by `servod-bench` (next to servoctl): `servoctl bench --help` is its help.
    #[command(disable_help_flag = true)]
    Bench(crate::forward::ForwardArgs),

    /// Run one of the papers' experiments in lockstep; write CSV, PNG figures and report.md.
    ///
    /// Run by `servod-experiment` (next to servoctl): `servoctl experiment --help` is its help.
    #[command(disable_help_flag = true)]
    Experiment(crate::forward::ForwardArgs),
}

/// Options of `watch`.
#[derive(Debug, Args)]
pub struct WatchArgs {
    /// Print at most this many samples per second (text default 10; JSON default: every sample).
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// Stop after printing this many lines.
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
}

/// What `servoctl plant` asks the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlantAction {
    /// Report the plant's state (no change).
    Status,
    /// Accept velocity commands (state VelocityControl).
    Enable,
    /// Hold; commands ignored (state Stopped).
    Stop,
    /// Stop now; no motion until `enable` (state EmergencyStop).
    Estop,
}

impl PlantAction {
    /// The `plant_control` request code.
    pub fn code(self) -> shm_types::PlantRequestCode {
        use shm_types::PlantRequestCode as C;
        match self {
            Self::Status => C::Status,
            Self::Enable => C::Enable,
            Self::Stop => C::Stop,
            Self::Estop => C::EmergencyStop,
        }
    }
}

/// Options of `demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Scheme to servo with.
    #[arg(long, default_value = "classic")]
    pub scheme: String,
    /// servod configuration file (passed as `servod --config FILE`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// viper-sim configuration file (passed as `viper-sim --config FILE`).
    #[arg(long, value_name = "FILE")]
    pub plant_config: Option<PathBuf>,
    /// Desired pose c*Mo: t_x t_y t_z (m) θu_x θu_y θu_z (deg).
    #[arg(long, num_args = 6, value_names = ["X", "Y", "Z", "RX", "RY", "RZ"], allow_negative_numbers = true)]
    pub target: Option<Vec<f64>>,
    /// Arm to servo: viper850 (built in), panda (the shipped
    /// robots/panda/panda.urdf, base panda_link0, tip panda_link8, from its
    /// ready pose, with the camera mount of robots/panda/servod.toml as
    /// both processes' --config unless --config / --plant-config is given;
    /// the files are looked up in the source tree servoctl was built from,
    /// then in robots/ next to the servoctl binary), or urdf:FILE with
    /// --base and --tip. Both servod and viper-sim get it. franka-sim: a
    /// simulated FR3 over its FCI (franka-sim, franka-plant, the virtual
    /// camera; see plants/franka/README.md); --config and --plant-config
    /// then name servod's and the camera's files.
    #[arg(long, default_value = "viper850", value_name = "ROBOT")]
    pub robot: String,
    /// Base link of a urdf:FILE robot.
    #[arg(long, value_name = "LINK")]
    pub base: Option<String>,
    /// Tip link of a urdf:FILE robot (the camera is mounted on it).
    #[arg(long, value_name = "LINK")]
    pub tip: Option<String>,
    /// Give up after this many seconds without convergence.
    #[arg(
        long,
        default_value_t = 20.0,
        value_name = "S",
        allow_negative_numbers = true
    )]
    pub timeout_s: f64,
    /// Converged when the feature error stays below this (px) ...
    #[arg(long, default_value_t = 0.5, value_name = "PX")]
    pub threshold_px: f64,
    /// ... for this long (ms).
    #[arg(long, default_value_t = 200.0, value_name = "MS")]
    pub settle_ms: f64,
    // --servod, --viper-sim
    #[command(flatten)]
    pub binaries: PairBinaries,
    /// Directory for the children's logs (default: a temporary directory).
    #[arg(long, value_name = "DIR")]
    pub log_dir: Option<PathBuf>,
    /// Camera in the loop: none (the plant's exact projections) or rendered
    /// (viper-sim renders an AprilTag board at 30 Hz, servod-vision detects
    /// it; servod accepts samples up to 100 ms old).
    #[arg(long, default_value = "none", value_parser = crate::demo_camera::CHOICES)]
    pub camera: String,
    /// With --camera none: viper-sim's exact features come from a camera at
    /// this rate (viper-sim --camera-rate-hz; servod pairs each frame with
    /// its joint history and predicts between frames), 0 < HZ ≤ 1000.
    #[arg(long, value_name = "HZ")]
    pub camera_rate_hz: Option<f64>,
    /// With --camera none: that camera's exposure → publication delay, ms
    /// (viper-sim --camera-latency-ms), 0 ..= 1000.
    #[arg(long, value_name = "MS")]
    pub camera_latency_ms: Option<f64>,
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
    fn negative_numbers_are_values_not_flags() {
        let cli = Cli::try_parse_from(["servoctl", "target", "--translation", "0", "-0.1", "0.5"])
            .expect("negative translation must parse");
        match cli.command {
            Command::Target {
                translation,
                thetau_deg,
            } => {
                assert_eq!(translation, vec![0.0, -0.1, 0.5], "translation as typed");
                assert_eq!(thetau_deg, vec![0.0; 3], "θu defaults to zero");
            }
            other => panic!("expected target, got {other:?}"),
        }
        let cli = Cli::try_parse_from(["servoctl", "set", "gpm.rho", "-2"]).expect("set -2");
        assert!(
            matches!(cli.command, Command::Set { ref value, .. } if value == "-2"),
            "a negative set value is a value"
        );
    }

    #[test]
    fn global_flags_are_accepted_after_the_subcommand() {
        let cli = Cli::try_parse_from(["servoctl", "status", "--json", "--namespace", "rig7"])
            .expect("global flags after the subcommand");
        assert!(cli.json, "--json is global");
        assert_eq!(cli.namespace, "rig7", "--namespace is global");
    }

    #[test]
    fn demo_target_needs_six_values() {
        let err = Cli::try_parse_from(["servoctl", "demo", "--target", "0", "0", "0.5"]);
        assert!(err.is_err(), "three values are not a pose");
    }
}
