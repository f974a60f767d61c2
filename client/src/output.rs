//! Human and JSON renderings of what `servoctl` reports. Every JSON shape is
//! one serde struct whose field names carry their units; every text rendering
//! is a pure function returning a `String`, so both are unit-tested here.
//! Non-finite numbers (NaN error when no image task) become JSON `null`.

use serde::Serialize;
use shm_types::{
    fault, limit, plant_flag, ControlResponse, JointState, ParamInfo, Telemetry, MAX_JOINTS,
};
use std::fmt::Write as _;

pub use servod_schemas::names::{fault_names, plant_state_name, robot_name, rt_names, RT_OPTIONS};

fn list_or_none(names: &[&str]) -> String {
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

/// Names of the set plant flags.
pub fn plant_flag_names(bits: u32) -> Vec<&'static str> {
    [
        (plant_flag::WATCHDOG, "watchdog"),
        (plant_flag::LOCKSTEP, "lockstep"),
        (plant_flag::LIMIT_HIT, "limit-hit"),
        (plant_flag::ROBOT_FAULT, "robot-fault"),
    ]
    .iter()
    .filter(|(b, _)| bits & b != 0)
    .map(|(_, n)| *n)
    .collect()
}

/// Names of the set per-joint limit flags.
pub fn limit_names(bits: u8) -> Vec<&'static str> {
    [
        (limit::AT_LOWER, "at-lower"),
        (limit::AT_UPPER, "at-upper"),
        (limit::SATURATED, "saturated"),
    ]
    .iter()
    .filter(|(b, _)| bits & b != 0)
    .map(|(_, n)| *n)
    .collect()
}

// ---------------------------------------------------------------- status

pub use servod_schemas::status::StatusReport;

/// The text of `servoctl status`.
pub fn status_text(r: &StatusReport) -> String {
    let mut o = String::new();
    let deg = |a: f64| a.to_degrees();
    let _ = writeln!(
        o,
        "servod on namespace {} (pid {}, up {:.1} s)",
        r.namespace, r.pid, r.uptime_s
    );
    let mut row = |k: &str, v: String| {
        let _ = writeln!(o, "  {k:<18}{v}");
    };
    row("scheme", r.scheme.clone());
    row("fault", list_or_none(&r.faults));
    row(
        "ticks",
        format!("{} (period {:.3} ms)", r.ticks, r.period_ms),
    );
    row("missed deadlines", r.missed_deadlines.to_string());
    row("worst compute", format!("{:.1} µs", r.worst_compute_us));
    row("lambda", format!("{:.4} 1/s", r.lambda_per_s));
    row(
        "error",
        format!("{} ({})", num(r.error_norm, 6), px(r.error_px)),
    );
    row("rejected samples", r.rejected_samples.to_string());
    row("fault ticks", r.fault_ticks.to_string());
    let t = r.target_translation_m;
    let th = r.target_thetau_rad;
    row(
        "target c*Mo",
        format!(
            "t = ({:.4}, {:.4}, {:.4}) m, θu = ({:.2}, {:.2}, {:.2}) deg",
            t[0],
            t[1],
            t[2],
            deg(th[0]),
            deg(th[1]),
            deg(th[2])
        ),
    );
    row(
        "real-time",
        format!(
            "requested {}; granted {}",
            list_or_none(&r.rt_requested),
            list_or_none(&r.rt_granted)
        ),
    );
    row(
        "lockstep",
        if r.lockstep { "yes" } else { "no" }.to_string(),
    );
    row(
        "timing",
        format!(
            "{} (phase {:.1} µs; {} ticks on samples, {} on deadlines)",
            r.timing, r.phase_us, r.sample_ticks, r.deadline_ticks
        ),
    );
    let missing: Vec<&str> = r
        .rt_requested
        .iter()
        .filter(|n| !r.rt_granted.contains(n))
        .copied()
        .collect();
    if !missing.is_empty() {
        let _ = writeln!(
            o,
            "warning: real-time options refused: {} (run servod with CAP_SYS_NICE / CAP_IPC_LOCK or as root)",
            missing.join(", ")
        );
    }
    o
}

/// A number with `digits` significant decimals, "n/a" when not finite.
fn num(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "n/a".to_string()
    }
}

/// A pixel error, "n/a px" when not an image task.
fn px(v: f64) -> String {
    format!("{} px", num(v, 2))
}

// ---------------------------------------------------------------- acks

/// `servoctl switch|gain|target|set --json`.
#[derive(Debug, Clone, Serialize)]
pub struct AckReport {
    pub ok: bool,
    pub request: &'static str,
    pub id: u64,
    pub applied_tick: u64,
    pub message: String,
}

impl AckReport {
    pub fn new(request: &'static str, r: &ControlResponse) -> Self {
        Self {
            ok: true,
            request,
            id: r.id,
            applied_tick: r.applied_tick,
            message: r.message.to_string(),
        }
    }

    /// One line: the daemon's message, or a generic acknowledgement.
    pub fn text(&self) -> String {
        if self.message.is_empty() {
            format!("ok: {} applied at tick {}", self.request, self.applied_tick)
        } else {
            format!("ok: {}", self.message)
        }
    }
}

// ---------------------------------------------------------------- params

/// One row of `servoctl params --json`.
#[derive(Debug, Clone, Serialize)]
pub struct ParamRow {
    pub index: u32,
    pub name: String,
    pub value: f64,
    pub default: f64,
    pub unit: String,
    pub min: f64,
    pub max: f64,
    /// Name of the current value for a choice parameter.
    pub choice: Option<String>,
    pub help: String,
}

impl From<&ParamInfo> for ParamRow {
    fn from(p: &ParamInfo) -> Self {
        Self {
            index: p.index,
            name: p.name.to_string(),
            value: p.value,
            default: p.default_value,
            unit: p.unit.to_string(),
            min: p.min,
            max: p.max,
            choice: choice_name(&p.help.to_string(), p.value),
            help: p.help.to_string(),
        }
    }
}

/// A parameter value: integers without decimals, others with up to 6 significant digits.
fn value(v: f64) -> String {
    if !v.is_finite() {
        return if v.is_nan() {
            "nan".into()
        } else if v > 0.0 {
            "∞".into()
        } else {
            "-∞".into()
        };
    }
    let a = v.abs();
    if a == 0.0 || (1e-6..1e15).contains(&a) {
        // Shortest text that reads back as the same number: 0.5, 20, 0.000001.
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// The name of choice `value` when `help` lists the choices the way servod
/// writes them ("… (choices: 0=current 1=desired 2=mean)").
pub fn choice_name(help: &str, value: f64) -> Option<String> {
    let list = help.split("(choices:").nth(1)?.split(')').next()?;
    list.split_whitespace().find_map(|pair| {
        let (k, name) = pair.split_once('=')?;
        (k.parse::<f64>().ok()? == value).then(|| name.trim_end_matches(',').to_string())
    })
}

/// "[min, max]" with infinite ends shown as ∞.
pub fn range(min: f64, max: f64) -> String {
    format!("[{}, {}]", value(min), value(max))
}

/// The table of `servoctl params`.
pub fn params_table(rows: &[ParamRow]) -> String {
    if rows.is_empty() {
        return "(no parameters)\n".to_string();
    }
    let header = ["name", "value", "default", "unit", "range", "help"];
    let cells: Vec<[String; 6]> = rows
        .iter()
        .map(|r| {
            [
                r.name.clone(),
                match &r.choice {
                    Some(c) => format!("{} ({c})", value(r.value)),
                    None => value(r.value),
                },
                value(r.default),
                r.unit.clone(),
                range(r.min, r.max),
                r.help.clone(),
            ]
        })
        .collect();
    let mut widths = header.map(|h| h.chars().count());
    for row in &cells {
        for (w, c) in widths.iter_mut().zip(row.iter()) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut o = String::new();
    let mut line = |cols: &[&str]| {
        let mut s = String::new();
        for (i, c) in cols.iter().enumerate() {
            if i + 1 == cols.len() {
                s.push_str(c);
            } else {
                let pad = widths[i] - c.chars().count();
                s.push_str(c);
                s.push_str(&" ".repeat(pad + 2));
            }
        }
        let _ = writeln!(o, "{}", s.trim_end());
    };
    line(&header);
    for row in &cells {
        let cols: Vec<&str> = row.iter().map(String::as_str).collect();
        line(&cols);
    }
    o
}

// ---------------------------------------------------------------- watch

pub use servod_schemas::telemetry::TelemetryRecord;

/// One human line of `servoctl watch`.
pub fn watch_line(t: &Telemetry) -> String {
    let scheme = if t.blend < 1.0 && t.blend_from.len > 0 {
        format!("{}→{} {:.0}%", t.blend_from, t.scheme, t.blend * 100.0)
    } else {
        t.scheme.to_string()
    };
    format!(
        "tick {:>9}  {:<10} fault {:<12} ‖e‖ {:>10}  err {:>9}  λ {:>6}  cost {:>9}  rank {}/{}  active {:>2}  α {:>5}  compute {:>6.1} µs",
        t.tick,
        scheme,
        fault::describe(t.fault),
        sci(t.error_norm),
        px(t.error_px),
        num(t.lambda, 3),
        sci(t.secondary_cost),
        t.task_rank,
        t.projector_rank,
        t.active_constraints,
        num(t.alpha, 2),
        t.compute_ns as f64 * 1e-3,
    )
}

/// Scientific notation with 3 decimals, "n/a" when not finite.
fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "n/a".to_string()
    }
}

// ---------------------------------------------------------------- joints

/// `servoctl joints --json`.
#[derive(Debug, Clone, Serialize)]
pub struct JointsReport {
    pub seq: u64,
    pub stamp_ns: u64,
    pub sim_time_s: f64,
    pub robot: &'static str,
    pub plant_state: &'static str,
    pub plant_flag_bits: u32,
    pub plant_flags: Vec<&'static str>,
    pub n_joints: u32,
    pub q_rad: Vec<f64>,
    pub dq_rad_per_s: Vec<f64>,
    pub q_min_rad: Vec<f64>,
    pub q_max_rad: Vec<f64>,
    pub limit_flags: Vec<Vec<&'static str>>,
    pub applied_command_seq: u64,
}

impl From<&JointState> for JointsReport {
    fn from(j: &JointState) -> Self {
        let n = (j.n_joints as usize).min(MAX_JOINTS);
        Self {
            seq: j.seq,
            stamp_ns: j.stamp_ns,
            sim_time_s: j.sim_time_ns as f64 * 1e-9,
            robot: robot_name(j.robot),
            plant_state: plant_state_name(j.plant_state),
            plant_flag_bits: j.plant_flags,
            plant_flags: plant_flag_names(j.plant_flags),
            n_joints: j.n_joints,
            q_rad: j.q[..n].to_vec(),
            dq_rad_per_s: j.dq[..n].to_vec(),
            q_min_rad: j.q_min[..n].to_vec(),
            q_max_rad: j.q_max[..n].to_vec(),
            limit_flags: j.limit_flags[..n].iter().map(|&b| limit_names(b)).collect(),
            applied_command_seq: j.applied_command_seq,
        }
    }
}

/// `servoctl plant … --json`: the plant's answer and its state after it.
#[derive(Debug, Clone, Serialize)]
pub struct PlantReport {
    /// The request: Status, Enable, Stop, EmergencyStop.
    pub request: String,
    /// The plant's `ResponseCode` name ("ok", "refused", …).
    pub code: String,
    pub message: String,
    /// `plant_state` after the request.
    pub plant_state: &'static str,
    pub plant_flags: Vec<&'static str>,
    pub applied_command_seq: u64,
    pub joints: JointsReport,
}

impl PlantReport {
    pub fn new(request: shm_types::PlantRequestCode, r: &shm_types::PlantResponse) -> Self {
        let joints = JointsReport::from(&r.joint_state);
        let code = match shm_types::ResponseCode::try_from(r.code) {
            Ok(shm_types::ResponseCode::Ok) => "ok".to_string(),
            Ok(c) => format!("{c:?}").to_lowercase(),
            Err(_) => format!("unknown code {}", r.code),
        };
        Self {
            request: format!("{request:?}"),
            code,
            message: r.message.to_string(),
            plant_state: joints.plant_state,
            plant_flags: joints.plant_flags.clone(),
            applied_command_seq: joints.applied_command_seq,
            joints,
        }
    }

    /// The text of `servoctl plant`.
    pub fn text(&self) -> String {
        format!(
            "plant {}: {}\nstate {}  flags: {}  applied command seq {}\n",
            self.request,
            self.message,
            self.plant_state,
            list_or_none(&self.plant_flags),
            self.applied_command_seq
        )
    }
}

impl JointsReport {
    /// The text of `servoctl joints` (angles in degrees for people).
    pub fn text(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "{} plant: {}  flags: {}  seq {}  sim time {:.3} s",
            self.robot,
            self.plant_state,
            list_or_none(&self.plant_flags),
            self.seq,
            self.sim_time_s
        );
        let _ = writeln!(
            o,
            "joint  {:>10}  {:>12}  {:>22}  flags",
            "q (deg)", "dq (deg/s)", "limits (deg)"
        );
        for i in 0..self.q_rad.len() {
            let flags = list_or_none(&self.limit_flags[i]);
            let _ = writeln!(
                o,
                "{:>5}  {:>10.3}  {:>12.3}  {:>22}  {}",
                i + 1,
                self.q_rad[i].to_degrees(),
                self.dq_rad_per_s[i].to_degrees(),
                format!(
                    "[{:.1}, {:.1}]",
                    self.q_min_rad[i].to_degrees(),
                    self.q_max_rad[i].to_degrees()
                ),
                flags
            );
        }
        o
    }
}

// ---------------------------------------------------------------- demo

/// `servoctl demo --json`.
#[derive(Debug, Clone, Serialize)]
pub struct DemoSummary {
    pub namespace: String,
    pub scheme: String,
    pub converged: bool,
    /// From the switch to the start of the settled window, s.
    pub time_to_converge_s: Option<f64>,
    pub final_error_px: f64,
    pub threshold_px: f64,
    pub settle_s: f64,
    pub timeout_s: f64,
    pub elapsed_s: f64,
    pub ticks: u64,
    pub missed_deadlines: u64,
    pub worst_compute_us: f64,
    pub faults: Vec<&'static str>,
    pub telemetry_samples: u64,
    pub telemetry_dropped: u64,
}

impl DemoSummary {
    /// The text summary of `servoctl demo`.
    pub fn text(&self) -> String {
        let mut o = String::new();
        let verdict = match (self.converged, self.time_to_converge_s) {
            (true, Some(t)) => format!("converged in {t:.3} s"),
            (true, None) => "converged".to_string(),
            (false, _) => format!("NOT converged within {:.1} s", self.timeout_s),
        };
        let _ = writeln!(
            o,
            "demo ({} on namespace {}): {verdict}",
            self.scheme, self.namespace
        );
        let mut row = |k: &str, v: String| {
            let _ = writeln!(o, "  {k:<20}{v}");
        };
        row("final error", px(self.final_error_px));
        row(
            "criterion",
            format!(
                "< {} px for {:.0} ms",
                self.threshold_px,
                self.settle_s * 1e3
            ),
        );
        row("ticks", self.ticks.to_string());
        row("missed deadlines", self.missed_deadlines.to_string());
        row(
            "worst tick compute",
            format!("{:.1} µs", self.worst_compute_us),
        );
        row("fault", list_or_none(&self.faults));
        if self.telemetry_dropped > 0 {
            row(
                "telemetry",
                format!(
                    "{} samples, {} dropped",
                    self.telemetry_samples, self.telemetry_dropped
                ),
            );
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{FixedText, PlantState, StatusSnapshot};

    fn snapshot() -> StatusSnapshot {
        StatusSnapshot {
            scheme: FixedText::new("gpm"),
            fault: fault::SENSOR_STALE | fault::PLANT_NOT_READY,
            lockstep: 0,
            ticks: 12_000,
            missed_deadlines: 3,
            worst_compute_ns: 123_400,
            lambda: 0.5,
            error_norm: 0.01,
            error_px: 12.345,
            period_ns: 1_000_000,
            uptime_ns: 12_000_000_000,
            pid: 42,
            rt_requested: 0b111,
            rt_granted: 0b010,
            target: [0.0, 0.0, 0.5, 0.0, 0.0, std::f64::consts::FRAC_PI_2],
            ..StatusSnapshot::default()
        }
    }

    #[test]
    fn status_text_names_faults_units_and_refused_rt_options() {
        let text = status_text(&StatusReport::new("rig", &snapshot()));
        assert!(
            text.contains("sensor-stale, plant-not-ready"),
            "fault names: {text}"
        );
        assert!(text.contains("123.4 µs"), "worst compute in µs: {text}");
        assert!(text.contains("12.35 px"), "error in px: {text}");
        assert!(
            text.contains("θu = (0.00, 0.00, 90.00) deg"),
            "θu in degrees: {text}"
        );
        assert!(
            text.contains("requested sched-fifo, mlockall, affinity; granted mlockall"),
            "rt options: {text}"
        );
        assert!(
            text.contains("refused: sched-fifo, affinity"),
            "rt warning: {text}"
        );
        assert!(
            text.contains("lockstep          no"),
            "lockstep row: {text}"
        );
    }

    #[test]
    fn status_json_has_units_in_field_names() {
        let json = serde_json::to_value(StatusReport::new("rig", &snapshot())).expect("json");
        assert_eq!(json["worst_compute_us"], 123.4, "µs field");
        assert_eq!(json["period_ms"], 1.0, "ms field");
        assert_eq!(json["lambda_per_s"], 0.5, "1/s field");
        assert_eq!(json["faults"][1], "plant-not-ready", "fault names list");
        assert_eq!(json["rt_granted"][0], "mlockall", "granted option names");
        assert_eq!(json["target_translation_m"][2], 0.5, "target t in m");
    }

    #[test]
    fn nan_error_is_null_in_json_and_na_in_text() {
        let mut s = snapshot();
        s.error_px = f64::NAN;
        let report = StatusReport::new("rig", &s);
        let json = serde_json::to_value(&report).expect("json");
        assert!(
            json["error_px"].is_null(),
            "NaN must be null, got {}",
            json["error_px"]
        );
        assert!(status_text(&report).contains("n/a px"), "NaN shown as n/a");
    }

    #[test]
    fn params_table_aligns_columns_and_shows_infinite_ranges() {
        let rows = vec![
            ParamRow {
                index: 0,
                name: "gpm.lambda".into(),
                value: 0.5,
                default: 0.5,
                unit: "1/s".into(),
                min: 0.0,
                max: f64::INFINITY,
                choice: None,
                help: "gain".into(),
            },
            ParamRow {
                index: 1,
                name: "gpm.rho".into(),
                value: 0.125,
                default: 0.1,
                unit: "".into(),
                min: 0.0,
                max: 0.5,
                choice: None,
                help: "activation threshold".into(),
            },
        ];
        let table = params_table(&rows);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), 3, "header + 2 rows: {table}");
        assert!(
            lines[0].starts_with("name        value  default"),
            "header: {table}"
        );
        assert!(lines[1].contains("[0, ∞]"), "infinite max: {table}");
        assert!(lines[2].contains("0.125"), "value digits: {table}");
        // Column of the help text, in characters (∞ is 3 bytes).
        let col = |l: &str| {
            let byte = l
                .find("help")
                .or_else(|| l.find("gain"))
                .or_else(|| l.find("activ"));
            byte.map(|b| l[..b].chars().count())
        };
        assert_eq!(col(lines[0]), col(lines[1]), "help column aligned: {table}");
        assert_eq!(col(lines[1]), col(lines[2]), "help column aligned: {table}");
    }

    #[test]
    fn parameter_values_keep_small_numbers_readable() {
        assert_eq!(value(0.000001), "0.000001", "1e-6 in plain digits");
        assert_eq!(value(1e-12), "1e-12", "tiny numbers in exponent form");
        assert_eq!(value(20.0), "20", "integers without decimals");
        assert_eq!(value(0.0), "0", "zero");
        assert_eq!(
            range(f64::NEG_INFINITY, 0.1),
            "[-∞, 0.1]",
            "infinite lower end"
        );
    }

    #[test]
    fn choice_parameters_show_the_name_of_their_value() {
        let help = "interaction matrix (choices: 0=current 1=desired 2=mean)";
        assert_eq!(choice_name(help, 2.0).as_deref(), Some("mean"), "2 is mean");
        assert_eq!(choice_name(help, 5.0), None, "no such choice");
        assert_eq!(choice_name("gain λ", 0.0), None, "not a choice parameter");
        let info = ParamInfo {
            name: FixedText::new("classic.interaction"),
            help: FixedText::new(help),
            value: 1.0,
            count: 1,
            ..ParamInfo::default()
        };
        let table = params_table(&[ParamRow::from(&info)]);
        assert!(
            table.contains("classic.interaction  1 (desired)"),
            "{table}"
        );
    }

    #[test]
    fn watch_line_shows_blend_fault_and_compute_time() {
        let t = Telemetry {
            tick: 77,
            scheme: FixedText::new("fusion"),
            blend_from: FixedText::new("classic"),
            blend: 0.25,
            fault: fault::SOLVER,
            error_norm: 0.002,
            error_px: 3.5,
            lambda: 0.7,
            task_rank: 8,
            projector_rank: 0,
            active_constraints: 2,
            compute_ns: 45_600,
            ..Telemetry::default()
        };
        let line = watch_line(&t);
        assert!(line.contains("classic→fusion 25%"), "blend: {line}");
        assert!(line.contains("solver-failure"), "fault: {line}");
        assert!(line.contains("3.50 px"), "error px: {line}");
        assert!(line.contains("rank 8/0"), "ranks: {line}");
        assert!(line.contains("cost       n/a"), "NaN cost: {line}");
        assert!(line.contains("45.6 µs"), "compute: {line}");
    }

    #[test]
    fn telemetry_record_keeps_only_the_used_weights_and_points() {
        let t = Telemetry {
            n_weights: 3,
            n_points: 4,
            ..Telemetry::default()
        };
        let r = TelemetryRecord::from(&t);
        assert_eq!(r.weights.len(), 3, "weights in use");
        assert_eq!(r.points_px.len(), 4, "points in use");
        let bad = Telemetry {
            n_weights: 10_000,
            n_points: 10_000,
            ..Telemetry::default()
        };
        let r = TelemetryRecord::from(&bad);
        assert_eq!(
            r.points_px.len(),
            shm_types::MAX_POINTS,
            "counts are clamped"
        );
    }

    #[test]
    fn joints_report_names_states_and_flags() {
        let mut j = JointState {
            n_joints: 6,
            plant_state: PlantState::VelocityControl.code(),
            plant_flags: plant_flag::LIMIT_HIT,
            ..JointState::default()
        };
        j.limit_flags[2] = limit::AT_UPPER | limit::SATURATED;
        j.q[0] = std::f64::consts::PI;
        let r = JointsReport::from(&j);
        assert_eq!(r.plant_state, "velocity-control", "state name");
        assert_eq!(r.plant_flags, vec!["limit-hit"], "plant flags");
        assert_eq!(
            r.limit_flags[2],
            vec!["at-upper", "saturated"],
            "joint 3 flags"
        );
        assert!(r.text().contains("180.000"), "q in degrees: {}", r.text());
    }

    #[test]
    fn demo_summary_text_states_the_verdict() {
        let mut s = DemoSummary {
            namespace: "demo-1".into(),
            scheme: "classic".into(),
            converged: true,
            time_to_converge_s: Some(2.5),
            final_error_px: 0.3,
            threshold_px: 0.5,
            settle_s: 0.2,
            timeout_s: 20.0,
            elapsed_s: 2.7,
            ticks: 2700,
            missed_deadlines: 1,
            worst_compute_us: 80.0,
            faults: vec![],
            telemetry_samples: 2700,
            telemetry_dropped: 0,
        };
        assert!(s.text().contains("converged in 2.500 s"), "{}", s.text());
        s.converged = false;
        assert!(
            s.text().contains("NOT converged within 20.0 s"),
            "{}",
            s.text()
        );
        let json = serde_json::to_value(&s).expect("json");
        assert_eq!(json["worst_compute_us"], 80.0, "µs in JSON");
    }
}
