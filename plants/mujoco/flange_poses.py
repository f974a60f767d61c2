"""Prints, as JSON, the flange pose fMe (panda_link8 in panda_link0) and the
camera pose fMc (vision convention) that the MuJoCo model gives at N
configurations drawn uniformly within the joint limits (fixed seed), with
the model's joint names, limits and speed limits, for the test comparing
them with servod's URDF chain (tests/tests/mujoco_model.rs).

    python plants/mujoco/flange_poses.py [N]
"""

import json
import pathlib
import sys

import mujoco
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import scene  # noqa: E402


def pose_of(rot, pos):
    m = np.eye(4)
    m[:3, :3] = np.asarray(rot).reshape(3, 3)
    m[:3, 3] = pos
    return m


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 25
    model = mujoco.MjModel.from_xml_path(str(HERE / "panda" / "panda.xml"))
    data = mujoco.MjData(model)
    base = model.body(scene.BASE_BODY).id
    flange = model.body(scene.FLANGE_BODY).id
    cam = model.camera(scene.CAMERA_NAME).id
    rng = np.random.default_rng(20261218)
    out = []
    for _ in range(n):
        q = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        w_m_f = pose_of(data.xmat[base], data.xpos[base])
        f_m_w = scene.inverse(w_m_f)
        f_m_e = f_m_w @ pose_of(data.xmat[flange], data.xpos[flange])
        f_m_c = f_m_w @ pose_of(data.cam_xmat[cam], data.cam_xpos[cam]) @ scene.C_M_J
        out.append({"q": q.tolist(), "f_m_e": f_m_e.tolist(), "f_m_c": f_m_c.tolist()})
    joints = {
        "names": [model.joint(i).name for i in range(model.njnt)],
        "q_min": model.jnt_range[:, 0].tolist(),
        "q_max": model.jnt_range[:, 1].tolist(),
        "dq_max": model.numeric("dq_max").data.tolist(),
    }
    json.dump(
        {"e_t_c_m": scene.E_T_C_M, "e_thetau_c_rad": scene.E_THETAU_C_RAD, "joints": joints, "poses": out},
        sys.stdout,
    )


if __name__ == "__main__":
    main()
