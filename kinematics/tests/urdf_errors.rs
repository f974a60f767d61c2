//! Bad URDFs and bad links give a clear error at load, never a panic; the
//! limits and joint kinds read from good ones; robot spec strings.

use kinematics::{JointKind, Robot, RobotSpec, RobotSpecError, UrdfError, UrdfRobot, MAX_DOF};
use proptest::prelude::*;
use std::f64::consts::PI;

/// A URDF of `joints` (each a full `<joint>` element) over links l0..l{n}.
fn urdf(links: usize, joints: &[String]) -> String {
    let links: String = (0..=links)
        .map(|i| format!("<link name=\"l{i}\"/>"))
        .collect();
    format!("<robot name=\"test\">{links}{}</robot>", joints.concat())
}

/// A joint from l{parent} to l{child} with the given type and extra body.
fn joint(name: &str, kind: &str, parent: usize, child: usize, body: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"l{parent}\"/><child link=\"l{child}\"/>\
         <origin xyz=\"0 0 0.1\" rpy=\"0 0 0\"/>{body}</joint>"
    )
}

const LIMIT: &str =
    "<axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" velocity=\"2\" effort=\"1\"/>";

/// A serial chain l0 → l1 → … → l{n} of revolute joints j1..j{n}.
fn serial(n: usize) -> String {
    let joints: Vec<String> = (1..=n)
        .map(|i| joint(&format!("j{i}"), "revolute", i - 1, i, LIMIT))
        .collect();
    urdf(n, &joints)
}

fn load_err(xml: &str, base: &str, tip: &str) -> UrdfError {
    match UrdfRobot::from_str(xml, base, tip) {
        Ok(r) => panic!("{base} → {tip} must be refused, got {} joints", r.dof()),
        Err(e) => e,
    }
}

/// The message names every `needle`.
fn assert_says(err: &UrdfError, needles: &[&str]) {
    let text = err.to_string();
    for needle in needles {
        assert!(
            text.contains(needle),
            "error must mention `{needle}`: {text}"
        );
    }
}

#[test]
fn a_serial_chain_loads_with_its_joint_names_kinds_and_limits() {
    let r = UrdfRobot::from_str(&serial(3), "l0", "l3").expect("a valid 3-joint chain");
    assert_eq!(r.dof(), 3, "three actuated joints");
    assert_eq!(
        r.joint_names(),
        ["j1", "j2", "j3"],
        "joint order, base first"
    );
    assert_eq!(r.robot_name(), "test", "the file's robot name");
    assert_eq!(r.name(), "urdf", "the model name configurations use");
    for i in 0..3 {
        assert_eq!(r.q_min()[i], -1.0, "q_min[{i}] from <limit lower>");
        assert_eq!(r.q_max()[i], 1.0, "q_max[{i}] from <limit upper>");
        assert_eq!(r.dq_max()[i], 2.0, "dq_max[{i}] from <limit velocity>");
        assert_eq!(r.joint_kind(i), JointKind::Revolute, "joint {i} kind");
    }
    for i in 3..MAX_DOF {
        assert_eq!(
            (r.q_min()[i], r.q_max()[i], r.dq_max()[i]),
            (0.0, 0.0, 0.0),
            "limits beyond dof are zero"
        );
    }
}

#[test]
fn a_sub_chain_between_inner_links_loads() {
    let r = UrdfRobot::from_str(&serial(4), "l1", "l3").expect("l1 → l3 of a 4-joint chain");
    assert_eq!(
        r.joint_names(),
        ["j2", "j3"],
        "only the joints between the links"
    );
}

#[test]
fn continuous_joints_get_two_turns_of_range_and_the_file_velocity() {
    let joints = [
        joint(
            "c",
            "continuous",
            0,
            1,
            "<axis xyz=\"0 0 1\"/><limit velocity=\"3\" effort=\"1\"/>",
        ),
        joint(
            "p",
            "prismatic",
            1,
            2,
            "<axis xyz=\"1 0 0\"/><limit lower=\"0\" upper=\"0.5\" velocity=\"0.2\" effort=\"1\"/>",
        ),
    ];
    let r = UrdfRobot::from_str(&urdf(2, &joints), "l0", "l2").expect("continuous + prismatic");
    assert_eq!(
        (r.q_min()[0], r.q_max()[0]),
        (-2.0 * PI, 2.0 * PI),
        "continuous: ±2π"
    );
    assert_eq!(
        r.dq_max()[0],
        3.0,
        "continuous velocity limit from the file"
    );
    assert_eq!(r.joint_kind(0), JointKind::Revolute, "continuous turns");
    assert_eq!(r.joint_kind(1), JointKind::Prismatic, "prismatic slides");
    assert_eq!(
        (r.q_min()[1], r.q_max()[1], r.dq_max()[1]),
        (0.0, 0.5, 0.2),
        "prismatic limits"
    );
}

#[test]
fn unparsable_xml_is_a_parse_error() {
    let err = load_err("<robot name=\"x\"><link name=\"a\"></robot>", "a", "a");
    assert!(matches!(err, UrdfError::Parse { .. }), "got {err:?}");
    let err = load_err("not xml at all", "a", "b");
    assert!(matches!(err, UrdfError::Parse { .. }), "got {err:?}");
}

#[test]
fn an_origin_without_three_numbers_is_a_parse_error() {
    let xml = serial(2).replacen("xyz=\"0 0 0.1\"", "xyz=\"0 0.1\"", 2);
    let xml = xml.replacen("xyz=\"0 0.1\"", "xyz=\"0 0 0.1\"", 1);
    let err = load_err(&xml, "l0", "l2");
    assert!(matches!(err, UrdfError::Parse { .. }), "got {err:?}");
    assert_says(&err, &["in joint `j2`", "expected 3"]);
}

#[test]
fn a_limit_without_velocity_is_a_parse_error_naming_the_joint() {
    let xml = serial(3).replacen(" velocity=\"2\"", "", 3).replacen(
        "<limit lower",
        "<limit velocity=\"2\" lower",
        2,
    );
    let err = load_err(&xml, "l0", "l3");
    assert!(matches!(err, UrdfError::Parse { .. }), "got {err:?}");
    assert_says(&err, &["in joint `j3`", "velocity"]);
}

#[test]
fn a_missing_file_names_the_path() {
    let err = UrdfRobot::from_file("/nonexistent/robot.urdf", "a", "b").expect_err("no file");
    assert!(matches!(err, UrdfError::Io { .. }), "got {err:?}");
    assert_says(&err, &["/nonexistent/robot.urdf"]);
}

#[test]
fn an_unknown_base_or_tip_link_lists_the_links() {
    let err = load_err(&serial(2), "base", "l2");
    assert!(
        matches!(err, UrdfError::UnknownLink { role: "base", .. }),
        "got {err:?}"
    );
    assert_says(&err, &["base link `base`", "l0, l1, l2"]);
    let err = load_err(&serial(2), "l0", "tool");
    assert!(
        matches!(err, UrdfError::UnknownLink { role: "tip", .. }),
        "got {err:?}"
    );
}

#[test]
fn a_joint_to_an_undefined_link_names_the_joint_and_the_link() {
    let joints = [
        joint("j1", "revolute", 0, 1, LIMIT),
        joint("j2", "revolute", 1, 9, LIMIT),
    ];
    let err = load_err(&urdf(1, &joints), "l0", "l1");
    assert!(
        matches!(err, UrdfError::UndefinedLink { role: "child", .. }),
        "got {err:?}"
    );
    assert_says(&err, &["j2", "l9"]);
}

#[test]
fn a_link_with_two_parents_is_a_closed_chain() {
    let joints = [
        joint("j1", "revolute", 0, 1, LIMIT),
        joint("j2", "revolute", 1, 2, LIMIT),
        joint("j3", "revolute", 0, 2, LIMIT),
    ];
    let err = load_err(&urdf(2, &joints), "l0", "l2");
    assert!(matches!(err, UrdfError::ClosedChain { .. }), "got {err:?}");
    assert_says(&err, &["l2", "j2", "j3"]);
}

#[test]
fn joints_in_a_cycle_are_a_loop() {
    // l1 → l2 → l1: each link has one parent, and neither reaches a root.
    let cycle = [
        joint("j2", "revolute", 1, 2, LIMIT),
        joint("j3", "revolute", 2, 1, LIMIT),
    ];
    let err = load_err(&urdf(2, &cycle), "l0", "l2");
    assert!(matches!(err, UrdfError::Loop { .. }), "got {err:?}");
}

#[test]
fn a_tip_not_below_the_base_is_not_connected() {
    // Two branches from l0: l0 → l1 and l0 → l2.
    let joints = [
        joint("j1", "revolute", 0, 1, LIMIT),
        joint("j2", "revolute", 0, 2, LIMIT),
    ];
    let err = load_err(&urdf(2, &joints), "l1", "l2");
    assert!(matches!(err, UrdfError::NotConnected { .. }), "got {err:?}");
    assert_says(&err, &["`l2` is not below base link `l1`", "l0"]);
}

#[test]
fn swapped_base_and_tip_say_so() {
    let err = load_err(&serial(2), "l2", "l0");
    assert!(matches!(err, UrdfError::NotConnected { .. }), "got {err:?}");
    assert_says(&err, &["swap --base and --tip"]);
}

#[test]
fn a_chain_of_fixed_joints_or_one_link_has_no_joint() {
    let joints = [joint("f", "fixed", 0, 1, "")];
    let err = load_err(&urdf(1, &joints), "l0", "l1");
    assert!(matches!(err, UrdfError::NoJoint { .. }), "got {err:?}");
    let err = load_err(&serial(2), "l1", "l1");
    assert!(matches!(err, UrdfError::NoJoint { .. }), "got {err:?}");
}

#[test]
fn more_than_max_dof_actuated_joints_are_refused_with_their_names() {
    let err = load_err(&serial(MAX_DOF + 1), "l0", &format!("l{}", MAX_DOF + 1));
    assert!(
        matches!(err, UrdfError::TooManyJoints { count, .. } if count == MAX_DOF + 1),
        "got {err:?}"
    );
    assert_says(&err, &["j1", &format!("at most {MAX_DOF}")]);
    let r = UrdfRobot::from_str(&serial(MAX_DOF + 1), "l1", &format!("l{}", MAX_DOF + 1))
        .expect("MAX_DOF joints of a longer chain load");
    assert_eq!(r.dof(), MAX_DOF, "the sub-chain has MAX_DOF joints");
}

#[test]
fn a_mimic_joint_on_the_chain_is_refused_and_one_off_the_chain_is_not() {
    let mimic = "<axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" velocity=\"2\" effort=\"1\"/><mimic joint=\"j1\"/>";
    let joints = [
        joint("j1", "revolute", 0, 1, LIMIT),
        joint("finger", "prismatic", 1, 2, mimic),
    ];
    let err = load_err(&urdf(2, &joints), "l0", "l2");
    assert!(matches!(err, UrdfError::Mimic { .. }), "got {err:?}");
    assert_says(&err, &["finger", "j1"]);
    let r = UrdfRobot::from_str(&urdf(2, &joints), "l0", "l1").expect("mimic beyond the tip");
    assert_eq!(r.dof(), 1, "the mimic joint is off the chain");
}

#[test]
fn floating_planar_and_spherical_joints_on_the_chain_are_refused() {
    for kind in ["floating", "planar", "spherical"] {
        let joints = [joint("odd", kind, 0, 1, LIMIT)];
        let err = load_err(&urdf(1, &joints), "l0", "l1");
        assert!(
            matches!(err, UrdfError::UnsupportedJoint { .. }),
            "{kind}: got {err:?}"
        );
        assert_says(&err, &["odd", kind]);
    }
}

#[test]
fn a_revolute_joint_without_limit_is_refused() {
    let joints = [joint("j1", "revolute", 0, 1, "<axis xyz=\"0 0 1\"/>")];
    let err = load_err(&urdf(1, &joints), "l0", "l1");
    assert!(matches!(err, UrdfError::Limits { .. }), "got {err:?}");
    assert_says(&err, &["j1", "no <limit> element"]);
}

#[test]
fn a_continuous_joint_without_velocity_limit_is_refused() {
    let joints = [joint("c", "continuous", 0, 1, "<axis xyz=\"0 0 1\"/>")];
    let err = load_err(&urdf(1, &joints), "l0", "l1");
    assert!(matches!(err, UrdfError::Limits { .. }), "got {err:?}");
    assert_says(&err, &["`c`", "velocity"]);
}

#[test]
fn inverted_or_empty_position_limits_are_refused() {
    let body = "<axis xyz=\"0 0 1\"/><limit lower=\"1\" upper=\"-1\" velocity=\"2\" effort=\"1\"/>";
    let err = load_err(&urdf(1, &[joint("j1", "revolute", 0, 1, body)]), "l0", "l1");
    assert!(matches!(err, UrdfError::Limits { .. }), "got {err:?}");
    assert_says(&err, &["[1, -1]"]);
}

#[test]
fn omitted_limits_of_a_urdf_1_2_file_are_unbounded_and_refused() {
    let body = "<axis xyz=\"0 0 1\"/><limit effort=\"1\"/>";
    let xml = urdf(1, &[joint("j1", "revolute", 0, 1, body)]).replace(
        "<robot name=\"test\">",
        "<robot name=\"test\" version=\"1.2\">",
    );
    let err = load_err(&xml, "l0", "l1");
    assert!(matches!(err, UrdfError::Limits { .. }), "got {err:?}");
    assert_says(&err, &["j1", "URDF 1.2"]);
}

#[test]
fn non_finite_numbers_on_the_chain_name_the_joint_and_field() {
    let cases = [
        (
            "origin xyz",
            serial(1).replace("xyz=\"0 0 0.1\"", "xyz=\"0 nan 0.1\""),
        ),
        (
            "origin rpy",
            serial(1).replace("rpy=\"0 0 0\"", "rpy=\"0 inf 0\""),
        ),
        (
            "axis xyz",
            serial(1).replace("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 NaN\"/>"),
        ),
        (
            "limit lower",
            serial(1).replace("lower=\"-1\"", "lower=\"nan\""),
        ),
        (
            "limit velocity",
            serial(1).replace("velocity=\"2\"", "velocity=\"NaN\""),
        ),
    ];
    for (field, xml) in cases {
        let err = load_err(&xml, "l0", "l1");
        assert!(
            matches!(&err, UrdfError::NonFinite { field: f, .. } if *f == field),
            "{field}: got {err:?}"
        );
        assert_says(&err, &["j1", field]);
    }
    let err = load_err(
        &serial(1).replace("upper=\"1\"", "upper=\"inf\""),
        "l0",
        "l1",
    );
    assert!(
        matches!(err, UrdfError::Limits { .. }),
        "infinite upper limit: got {err:?}"
    );
}

#[test]
fn a_zero_axis_is_refused() {
    let xml = serial(1).replace("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>");
    let err = load_err(&xml, "l0", "l1");
    assert!(matches!(err, UrdfError::ZeroAxis { .. }), "got {err:?}");
}

#[test]
fn links_fixed_below_the_tip_give_their_pose_and_others_are_refused() {
    let joints = [
        joint("j1", "revolute", 0, 1, LIMIT),
        joint("mount", "fixed", 1, 2, ""),
        joint("j3", "revolute", 1, 3, LIMIT),
    ];
    let r = UrdfRobot::from_str(&urdf(3, &joints), "l0", "l1").expect("valid");
    let e_m_c = r.e_m_link("l2").expect("l2 is fixed to the tip");
    assert!(
        (e_m_c.translation.vector.z - 0.1).abs() < 1e-15,
        "the mount origin, got {e_m_c}"
    );
    assert_eq!(
        r.e_m_link("l1").expect("the tip itself"),
        Default::default(),
        "identity"
    );
    let err = r.e_m_link("l3").expect_err("l3 moves with j3");
    assert!(matches!(err, UrdfError::NotOnTip { .. }), "got {err:?}");
    assert_says(&err, &["l3", "l1, l2"]);
}

#[test]
fn robot_specs_parse_builtin_names_and_urdf_files() {
    assert_eq!(
        "viper850".parse::<RobotSpec>().unwrap(),
        RobotSpec::Builtin("viper850")
    );
    let spec: RobotSpec = "urdf:robots/panda/panda.urdf".parse().expect("a URDF spec");
    assert_eq!(spec, RobotSpec::Urdf("robots/panda/panda.urdf".into()));
    assert_eq!(
        spec.to_string(),
        "urdf:robots/panda/panda.urdf",
        "Display round-trips"
    );
    let err = "puma560".parse::<RobotSpec>().expect_err("unknown name");
    assert!(
        err.to_string().contains("viper850, gantry6, cartesian2d"),
        "{err}"
    );
    assert!(matches!(
        "urdf:".parse::<RobotSpec>(),
        Err(RobotSpecError::EmptyPath)
    ));
}

#[test]
fn robot_specs_load_builtins_without_links_and_urdfs_with_both() {
    for name in kinematics::ROBOT_NAMES {
        let robot = name
            .parse::<RobotSpec>()
            .unwrap()
            .load(None, None)
            .expect("built-in");
        assert_eq!(robot.name(), name, "by_name and RobotSpec agree");
        let err = name.parse::<RobotSpec>().unwrap().load(Some("a"), None);
        assert!(
            matches!(err, Err(RobotSpecError::LinksForBuiltin { .. })),
            "{name} takes no links"
        );
    }
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../robots/viper850/viper850.urdf"
    );
    let spec: RobotSpec = format!("urdf:{path}").parse().unwrap();
    let robot = spec
        .load(Some("base_link"), Some("flange"))
        .expect("the shipped Viper URDF");
    assert_eq!(robot.dof(), 6, "six joints");
    let err = spec
        .load(Some("base_link"), None)
        .map(|_| ())
        .expect_err("no tip");
    assert!(err.to_string().contains("--tip"), "{err}");
    let err = spec
        .load(Some("base_link"), Some("nowhere"))
        .map(|_| ())
        .expect_err("bad tip");
    assert!(err.to_string().contains("nowhere"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Truncated or corrupted files give an error or a robot, never a panic.
    #[test]
    fn a_damaged_urdf_never_panics(cut in 0usize..2000, at in 0usize..2000, byte in 0u8..128) {
        let good = serial(4);
        let mut damaged = good.as_bytes()[..cut.min(good.len())].to_vec();
        if let Some(b) = damaged.get_mut(at) {
            *b = byte;
        }
        if let Ok(text) = String::from_utf8(damaged) {
            let _ = UrdfRobot::from_str(&text, "l0", "l4");
        }
    }
}
