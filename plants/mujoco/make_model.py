"""Derives plants/mujoco/panda/panda.xml (MJCF) from the Panda URDF of the
`example-robot-data` package, the same file servod reads as
robots/panda/panda.urdf.

What changes on the way, and why:
- visual meshes (COLLADA, which MuJoCo cannot read) are dropped; the
  collision STL meshes are copied beside the model and shown instead;
- the finger joints are fixed (the gripper is not part of the servo task);
- MuJoCo's URDF import keeps every link as a body (`fusestatic="false"`),
  so panda_link8 (the flange) and panda_hand stay frames of their own;
- body poses and inertias are rewritten from the compiled model with full
  double precision (MuJoCo's own XML writer rounds to 6 digits);
- added: the URDF speed limits (custom numeric `dq_max`), 1 kHz time step, gravity, joint armature (rotor inertia seen
  through the gearbox, as on the real drives), torque motors limited to
  the URDF efforts, contacts off, the eye-in-hand camera on the flange.

Run from the repository root with the test venv (pip install
example-robot-data==6.0.0 first):  python plants/mujoco/make_model.py
"""

import math
import pathlib
import re
import shutil
import sys
import xml.etree.ElementTree as ET

import mujoco

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "panda"
sys.path.insert(0, str(HERE))
import scene  # noqa: E402  (camera mount and intrinsics shared with the plant)

#: Rotor inertia reflected through the gearbox, kg m² (order of the Panda's).
ARMATURE = [0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]


def package_dir() -> pathlib.Path:
    import importlib.util

    spec = importlib.util.find_spec("cmeel")
    roots = [pathlib.Path(p) for p in sys.path if p]
    for r in roots:
        d = r / "cmeel.prefix/share/example-robot-data/robots/panda_description"
        if d.is_dir():
            return d
    raise SystemExit(f"example-robot-data is not installed in this interpreter ({spec})")


def clean_urdf(text: str) -> str:
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    text = text.replace("package://example-robot-data/robots/panda_description/meshes/collision/", "meshes/")
    text = re.sub(r'(<joint name="panda_finger_joint\d" )type="prismatic"', r'\1type="fixed"', text)
    compiler = '<mujoco><compiler strippath="false" fusestatic="false" discardvisual="false"/></mujoco>'
    return re.sub(r"(<robot [^>]*>)", r"\1" + compiler, text, count=1)


def fmt(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def full_precision(root: ET.Element, model) -> None:
    """Body frames and inertias from the compiled model, every digit kept."""
    for body in root.iter("body"):
        b = model.body(body.get("name"))
        body.set("pos", fmt(b.pos))
        body.set("quat", fmt(b.quat))
        inertial = body.find("inertial")
        if inertial is not None:
            inertial.attrib.clear()
            inertial.set("pos", fmt(b.ipos))
            inertial.set("quat", fmt(b.iquat))
            inertial.set("mass", repr(float(b.mass[0])))
            inertial.set("diaginertia", fmt(b.inertia))


def speed_limits(urdf_text: str) -> list[float]:
    """URDF velocity limits of the arm joints (MuJoCo's import keeps none)."""
    root = ET.fromstring(urdf_text)
    return [
        float(j.find("limit").get("velocity"))
        for j in root.iter("joint")
        if j.get("type") == "revolute" and j.get("name", "").startswith("panda_joint")
    ]


def add_plant_parts(root: ET.Element, model, dq_max: list[float]) -> None:
    root.insert(
        1,
        ET.fromstring(
            '<option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"><flag contact="disable"/></option>'
        ),
    )
    custom = ET.SubElement(root, "custom")
    ET.SubElement(custom, "numeric", name="dq_max", data=fmt(dq_max))
    actuators = ET.SubElement(root, "actuator")
    for i in range(model.njnt):
        j = model.joint(i)
        name = j.name
        effort = float(model.jnt_actfrcrange[i][1])
        joint = next(e for e in root.iter("joint") if e.get("name") == name)
        joint.set("armature", repr(ARMATURE[i]))
        ET.SubElement(
            actuators,
            "motor",
            name=f"{name}_torque",
            joint=name,
            ctrllimited="true",
            ctrlrange=f"{-effort!r} {effort!r}",
        )
    flange = next(b for b in root.iter("body") if b.get("name") == scene.FLANGE_BODY)
    pos, quat = scene.mujoco_camera_in_flange()
    ET.SubElement(
        flange,
        "camera",
        name=scene.CAMERA_NAME,
        pos=fmt(pos),
        quat=fmt(quat),
        fovy=repr(scene.fovy_deg()),
    )


def main() -> None:
    src = package_dir()
    OUT.mkdir(exist_ok=True)
    (OUT / "meshes").mkdir(exist_ok=True)
    for stl in sorted((src / "meshes/collision").glob("*.stl")):
        shutil.copy(stl, OUT / "meshes" / stl.name)
    shutil.copy(src / "LICENSE", OUT / "LICENSE")
    urdf = OUT / "panda_clean.urdf"
    urdf.write_text(clean_urdf((src / "urdf/panda.urdf").read_text()))
    try:
        model = mujoco.MjModel.from_xml_path(str(urdf))
        raw = OUT / "raw.xml"
        mujoco.mj_saveLastXML(str(raw), model)
        root = ET.parse(raw).getroot()
        raw.unlink()
    finally:
        urdf.unlink()
    full_precision(root, model)
    for geom in root.iter("geom"):
        geom.set("contype", "0")
        geom.set("conaffinity", "0")
    add_plant_parts(root, model, speed_limits((src / "urdf/panda.urdf").read_text()))
    ET.indent(root)
    header = (
        "<!-- Franka Emika Panda for servod's MuJoCo plant, derived by plants/mujoco/make_model.py\n"
        "     from the URDF and collision meshes of example-robot-data 6.0.0 (Apache-2.0, see LICENSE).\n"
        "     Do not edit by hand: rerun the script. -->\n"
    )
    (OUT / "panda.xml").write_text(header + ET.tostring(root, encoding="unicode") + "\n")
    check = mujoco.MjModel.from_xml_path(str(OUT / "panda.xml"))
    print(f"wrote {OUT / 'panda.xml'}: {check.nq} joints, {check.nu} actuators, {check.ncam} camera")


if __name__ == "__main__":
    main()
