//! The shipped configuration files — `daemon/servod.example.toml` and the
//! service's `packaging/servod.toml` — are valid as shipped, still valid
//! with every commented key switched on, document every key of
//! `DaemonConfig` and every scheme parameter, and the example's commented
//! values are the daemon's real defaults.

use daemon::config::{self, ConstraintConfig, DaemonConfig, DesiredPose, ParamValue, RtConfig};
use daemon::controller::DIMS;
use servo::registry::Registry;
use std::path::PathBuf;

const EXAMPLE: &str = "servod.example.toml";
const PACKAGED: &str = "../packaging/servod.toml";

fn read(rel: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The file with every commented `# key = value` line switched on.
fn uncommented(text: &str) -> String {
    text.lines()
        .map(|line| {
            let Some(rest) = line.strip_prefix("# ") else {
                return line.to_string();
            };
            let key_len = rest
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(rest.len());
            let is_key = key_len > 0 && rest[key_len..].trim_start().starts_with('=');
            if is_key {
                rest.to_string()
            } else {
                line.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn parse(rel: &str, text: &str) -> DaemonConfig {
    config::parse(text).unwrap_or_else(|p| panic!("{rel} does not parse: {p:?}"))
}

fn resolve(rel: &str, cfg: &DaemonConfig) -> config::Resolved {
    cfg.resolve()
        .unwrap_or_else(|p| panic!("{rel} does not resolve: {p:?}"))
}

#[test]
fn the_shipped_example_config_resolves() {
    let text = read(EXAMPLE);
    let r = resolve(EXAMPLE, &parse(EXAMPLE, &text));
    assert_eq!(r.namespace, "servod", "default namespace");
    assert_eq!(r.controller.initial_scheme, "hold", "starts holding");
}

#[test]
fn the_packaged_service_config_resolves_and_asks_for_real_time() {
    let text = read(PACKAGED);
    let r = resolve(PACKAGED, &parse(PACKAGED, &text));
    assert!(r.rt.priority.is_some(), "the service runs SCHED_FIFO");
    assert!(r.rt.lock_memory, "the service locks its memory");
    assert_eq!(
        r.controller.initial_scheme, "hold",
        "the service starts at zero velocity and servos on request"
    );
    assert!(
        !r.controller.lockstep,
        "the service runs in real time, not lockstep"
    );
}

/// Every key of the configuration tree is set: destructured without `..`,
/// so a new key fails to compile here until it is documented.
fn assert_every_key_set(rel: &str, cfg: &DaemonConfig) {
    let DaemonConfig {
        namespace,
        scheme,
        task,
        lockstep,
        timing,
        sample_wait,
        lock_slack_us,
        period_us,
        max_sample_age_ms,
        stale_frames,
        feature_prediction,
        blend_s,
        log_level,
        robot,
        base_link,
        tip_link,
        limits,
        rt,
        camera,
        target,
        constraints,
        shaping,
        schemes,
    } = cfg;
    let config::ShapingConfig {
        profile,
        share,
        acceleration_rad_s2,
        jerk_rad_s3,
    } = shaping;
    let daemon::robot::LimitsConfig {
        q_min,
        q_max,
        dq_max,
    } = limits;
    let RtConfig {
        priority,
        cpu,
        lock_memory,
        spin_us,
    } = rt;
    let config::CameraMount {
        e_t_c_m,
        e_thetau_c_rad,
    } = camera;
    let DesiredPose {
        cd_t_o_m,
        cd_thetau_o_rad,
    } = target;
    let ConstraintConfig {
        visibility,
        eye_to_hand,
        min_visible_points,
    } = constraints;
    let keys = [
        ("namespace", namespace.is_some()),
        ("scheme", scheme.is_some()),
        ("task", task.is_some()),
        ("lockstep", lockstep.is_some()),
        ("timing", timing.is_some()),
        ("sample_wait", sample_wait.is_some()),
        ("lock_slack_us", lock_slack_us.is_some()),
        ("period_us", period_us.is_some()),
        ("max_sample_age_ms", max_sample_age_ms.is_some()),
        ("stale_frames", stale_frames.is_some()),
        ("feature_prediction", feature_prediction.is_some()),
        ("blend_s", blend_s.is_some()),
        ("log_level", log_level.is_some()),
        ("robot", robot.is_some()),
        ("base_link", base_link.is_some()),
        ("tip_link", tip_link.is_some()),
        ("limits.q_min", q_min.is_some()),
        ("limits.q_max", q_max.is_some()),
        ("limits.dq_max", dq_max.is_some()),
        ("rt.priority", priority.is_some()),
        ("rt.cpu", cpu.is_some()),
        ("rt.lock_memory", lock_memory.is_some()),
        ("rt.spin_us", spin_us.is_some()),
        ("camera.e_t_c_m", e_t_c_m.is_some()),
        ("camera.e_thetau_c_rad", e_thetau_c_rad.is_some()),
        ("target.cd_t_o_m", cd_t_o_m.is_some()),
        ("target.cd_thetau_o_rad", cd_thetau_o_rad.is_some()),
        ("constraints.visibility", visibility.is_some()),
        ("constraints.eye_to_hand", eye_to_hand.is_some()),
        (
            "constraints.min_visible_points",
            min_visible_points.is_some(),
        ),
        ("shaping.profile", profile.is_some()),
        ("shaping.share", share.is_some()),
        ("shaping.acceleration_rad_s2", acceleration_rad_s2.is_some()),
        ("shaping.jerk_rad_s3", jerk_rad_s3.is_some()),
    ];
    for (key, set) in keys {
        assert!(set, "{rel} does not document `{key}`");
    }
    let registry = Registry::new(DIMS);
    for i in 0..registry.len() {
        let law = registry.get(i);
        let table = schemes
            .get(law.name())
            .unwrap_or_else(|| panic!("{rel} has no [schemes.{}] table", law.name()));
        for spec in law.params().specs() {
            assert!(
                table.contains_key(spec.name),
                "{rel} does not document schemes.{}.{}",
                law.name(),
                spec.name
            );
        }
    }
}

#[test]
fn both_files_document_every_daemon_key_and_every_scheme_parameter() {
    for rel in [EXAMPLE, PACKAGED] {
        let all = uncommented(&read(rel));
        let cfg = parse(rel, &all);
        resolve(rel, &cfg);
        assert_every_key_set(rel, &cfg);
    }
}

#[test]
fn the_example_documents_the_real_defaults() {
    let cfg = parse(EXAMPLE, &uncommented(&read(EXAMPLE)));
    let documented = resolve(EXAMPLE, &cfg);
    let default = resolve("defaults", &DaemonConfig::default());
    assert_eq!(
        documented.controller, default.controller,
        "loop settings: the commented values must be the defaults"
    );
    assert_eq!(documented.namespace, default.namespace, "namespace");
    assert_eq!(documented.log_level, default.log_level, "log_level");
    assert_eq!(documented.spin_us, default.spin_us, "rt.spin_us");
    assert_eq!(
        documented.rt.lock_memory, default.rt.lock_memory,
        "rt.lock_memory"
    );
    let (d, t) = (&documented.task, &default.task);
    assert_eq!(d.kind, t.kind, "task");
    assert_eq!(
        (
            d.visibility_constraints,
            d.eye_to_hand_constraints,
            d.min_visible_points
        ),
        (
            t.visibility_constraints,
            t.eye_to_hand_constraints,
            t.min_visible_points
        ),
        "constraints"
    );
    for (what, a, b) in [("camera", d.e_m_c, t.e_m_c), ("target", d.cd_m_o, t.cd_m_o)] {
        let dt = (a.translation.vector - b.translation.vector).norm();
        let dr = a.rotation.angle_to(&b.rotation);
        assert!(
            dt < 1e-9 && dr < 1e-5,
            "{what}: documented pose differs from the default by {dt} m, {dr} rad"
        );
    }
    // Scheme parameters: applied to a registry, every value is the default.
    let defaults = Registry::new(DIMS);
    let mut applied = Registry::new(DIMS);
    for (scheme, name, value) in &documented.params {
        let i = applied.index_of(scheme).expect("known scheme");
        let params = applied.get_mut(i).params_mut();
        match value {
            ParamValue::Number(v) => params.set(name, *v),
            ParamValue::Choice(c) => params.set_choice(name, c),
        }
        .unwrap_or_else(|e| panic!("schemes.{scheme}.{name}: {e:?}"));
    }
    for i in 0..defaults.len() {
        let (a, b) = (applied.get(i), defaults.get(i));
        for (k, spec) in b.params().specs().iter().enumerate() {
            assert_eq!(
                a.params().get(k),
                b.params().get(k),
                "schemes.{}.{}: documented value is not the default",
                b.name(),
                spec.name
            );
        }
    }
}

#[test]
fn commented_prose_is_not_mistaken_for_keys() {
    let text = "# Gain λ of q̇ = −λ J⁺ e\n# lambda = 0.5\n#lambda = 1\n";
    assert_eq!(
        uncommented(text),
        "# Gain λ of q̇ = −λ J⁺ e\nlambda = 0.5\n#lambda = 1",
        "only `# key = value` lines are switched on"
    );
}
