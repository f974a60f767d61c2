"""What the MuJoCo plant's camera sees: the same pinhole model and target as
viper-sim (sim_plant/src/scene.rs), with the camera pose read from MuJoCo.

Frames: `f` the robot base (panda_link0), `e` the flange (panda_link8, the
tip servod is given), `c` the camera in the computer-vision convention of
servod and ViSP (z forward, x right, y down), `o` the target. MuJoCo's own
camera looks along its −z with y up: cMj = Rx(π).
"""

import math
import pathlib
import tomllib

import numpy as np

from servod import wire

BASE_BODY = "panda_link0"
FLANGE_BODY = "panda_link8"
CAMERA_NAME = "eye_in_hand"

#: Pinhole intrinsics (pixels) and image size: viper-sim's default camera.
PX, PY, U0, V0, WIDTH, HEIGHT = 868.0, 869.0, 314.8, 254.1, 640.0, 480.0

#: Camera mount eMc, from the configuration servod is given (one source).
SERVOD_CONFIG = pathlib.Path(__file__).resolve().parent / "servod-panda.toml"
_MOUNT = tomllib.loads(SERVOD_CONFIG.read_text())["camera"]
E_T_C_M = tuple(_MOUNT["e_t_c_m"])
E_THETAU_C_RAD = tuple(_MOUNT["e_thetau_c_rad"])

#: Initial joint positions: the Panda's "ready" pose (camera looking down).
Q0_RAD = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)

#: Target: a 0.2 m square, placed at cMo(q0) = (C_T_O_M, C_THETAU_O_RAD) as
#: viper-sim places its own (slightly offset and rotated).
TARGET_SIZE_M = 0.2
C_T_O_M = (0.03, 0.02, 0.65)
C_THETAU_O_RAD = (0.10, -0.10, 0.35)


def rotation(thetau) -> np.ndarray:
    """Rodrigues: the rotation matrix of a θu vector."""
    tu = np.asarray(thetau, dtype=float)
    a = np.linalg.norm(tu)
    if a < 1e-12:
        return np.eye(3)
    k = tu / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def thetau(r: np.ndarray) -> np.ndarray:
    """θu of a rotation matrix (through its quaternion, w ≥ 0, as servod)."""
    q = np.empty(4)
    import mujoco

    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).reshape(9))
    w, v = q[0], q[1:]
    if w < 0:
        w, v = -w, -v
    n = np.linalg.norm(v)
    if n < 1e-8:
        return v * (2.0 / w)
    return v * (2.0 * math.atan2(n, w) / n)


def pose(t, tu) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rotation(tu)
    m[:3, 3] = t
    return m


def inverse(m: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = m[:3, :3].T
    out[:3, 3] = -m[:3, :3].T @ m[:3, 3]
    return out


#: MuJoCo camera frame in the vision camera frame: a half turn about x.
C_M_J = np.diag([1.0, -1.0, -1.0, 1.0])


def e_m_c() -> np.ndarray:
    return pose(E_T_C_M, E_THETAU_C_RAD)


def mujoco_camera_in_flange():
    """Position and quaternion (w, x, y, z) of MuJoCo's camera in the flange body."""
    import mujoco

    e_m_j = e_m_c() @ C_M_J
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, e_m_j[:3, :3].reshape(9).copy())
    return e_m_j[:3, 3], q


def fovy_deg() -> float:
    """Vertical field of view of the intrinsics, for MuJoCo's renderer."""
    return math.degrees(2 * math.atan(HEIGHT / (2 * PY)))


def target_points() -> np.ndarray:
    h = TARGET_SIZE_M / 2
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


class Scene:
    """The target fixed in the base frame, placed from cMo at the initial camera pose."""

    def __init__(self, f_m_c0: np.ndarray):
        self.f_m_o = f_m_c0 @ pose(C_T_O_M, C_THETAU_O_RAD)
        self.o_points = target_points()

    def observe(self, f_m_c: np.ndarray, out: "wire.SensorSample") -> None:
        """Fills camera, points, model and cMo of `out` (not seq/stamps)."""
        c_m_o = inverse(f_m_c) @ self.f_m_o
        cam = out.camera
        cam.px, cam.py, cam.u0, cam.v0, cam.width_px, cam.height_px = PX, PY, U0, V0, WIDTH, HEIGHT
        out.n_points = len(self.o_points)
        for i, o_p in enumerate(self.o_points):
            c_p = c_m_o[:3, :3] @ o_p + c_m_o[:3, 3]
            p = out.points[i]
            z = float(c_p[2])
            if z == 0.0:
                p.x = p.y = p.u_px = p.v_px = p.z_m = 0.0
                p.visible = 0
            else:
                x, y = c_p[0] / z, c_p[1] / z
                u, v = U0 + PX * x, V0 + PY * y
                p.x, p.y, p.u_px, p.v_px, p.z_m = float(x), float(y), float(u), float(v), z
                p.visible = int(z > 0 and 0 <= u < WIDTH and 0 <= v < HEIGHT)
            out.o_p_points_m[i][0], out.o_p_points_m[i][1], out.o_p_points_m[i][2] = map(float, o_p)
        t = c_m_o[:3, 3]
        tu = thetau(c_m_o[:3, :3])
        for k in range(3):
            out.c_t_o_m[k] = float(t[k])
            out.c_thetau_o_rad[k] = float(tu[k])
