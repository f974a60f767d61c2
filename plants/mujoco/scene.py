"""What the MuJoCo plant's camera sees: viper-sim's pinhole model and target
(sim_plant/src/scene.rs), with the camera pose read from MuJoCo and the
intrinsics of MuJoCo's renderer (`Intrinsics`: from the camera's fovy and the
image size), so that exact features and rendered frames (render.py) agree.

Frames: `f` the robot base (panda_link0), `e` the flange (panda_link8, the
tip servod is given), `c` the camera in the computer-vision convention of
servod and ViSP (z forward, x right, y down), `o` the target. MuJoCo's own
camera looks along its −z with y up: cMj = Rx(π).
"""

import ctypes
import math
import pathlib
import tomllib

import numpy as np

from servod import wire

BASE_BODY = "panda_link0"
FLANGE_BODY = "panda_link8"
CAMERA_NAME = "eye_in_hand"

#: The lens the MJCF's camera was made with (make_model.py writes its fovy):
#: viper-sim's vertical focal length, 869 px over 480 rows.
DESIGN_FOCAL_PX, DESIGN_HEIGHT_PX = 869.0, 480.0
#: Default image size, px.
WIDTH, HEIGHT = 640, 480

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
    """Vertical field of view of the design lens, for the MJCF's camera."""
    return math.degrees(2 * math.atan(DESIGN_HEIGHT_PX / (2 * DESIGN_FOCAL_PX)))


class Intrinsics:
    """Pinhole intrinsics of MuJoCo's camera at a resolution, px.

    MuJoCo's renderer is an OpenGL perspective of vertical field of view
    `fovy` with square pixels, centred on the image: px = py =
    (height / 2) / tan(fovy / 2). Pixel-centre convention: the centre of
    pixel (column i, row j) is at (u, v) = (i, j), as in ViSP and servod's
    camera model, so the image spans [-0.5, width - 0.5] and the principal
    point is u0 = (width - 1) / 2, v0 = (height - 1) / 2. AprilTag (and so
    ViSP's `getPolygon()`) puts pixel (0, 0)'s centre at (0.5, 0.5): subtract
    0.5 from its corners to compare them with these projections.
    """

    def __init__(self, fovy_deg_: float, width: int, height: int):
        if not (0 < fovy_deg_ < 180 and width > 0 and height > 0):
            raise ValueError(f"camera: fovy {fovy_deg_} deg, {width} x {height} px")
        f = (height / 2) / math.tan(math.radians(fovy_deg_) / 2)
        self.px = self.py = f
        self.u0, self.v0 = (width - 1) / 2, (height - 1) / 2
        self.width, self.height = int(width), int(height)

    def __repr__(self) -> str:
        return f"Intrinsics(px={self.px:.3f}, py={self.py:.3f}, u0={self.u0}, v0={self.v0}, {self.width}x{self.height})"


def target_points() -> np.ndarray:
    h = TARGET_SIZE_M / 2
    return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


#: An `ImagePoint` as numpy sees it (x, y, u, v, z, visible; 48 bytes).
POINT_DTYPE = np.dtype(
    {
        "names": ["x", "y", "u_px", "v_px", "z_m", "visible"],
        "formats": ["<f8", "<f8", "<f8", "<f8", "<f8", "<u4"],
        "offsets": [wire.ImagePoint.x.offset, wire.ImagePoint.y.offset, wire.ImagePoint.u_px.offset,
                    wire.ImagePoint.v_px.offset, wire.ImagePoint.z_m.offset, wire.ImagePoint.visible.offset],
        "itemsize": ctypes.sizeof(wire.ImagePoint),
    }
)


class Scene:
    """The target fixed in the base frame, placed from cMo at the initial
    camera pose, seen through `intrinsics` (those of the rendered image)."""

    def __init__(self, f_m_c0: np.ndarray, intrinsics: Intrinsics):
        self.f_m_o = f_m_c0 @ pose(C_T_O_M, C_THETAU_O_RAD)
        self.o_points = target_points()
        self.k = intrinsics
        # What never changes (intrinsics, the target's model), filled once.
        t = wire.SensorSample()
        cam = t.camera
        k = intrinsics
        cam.px, cam.py, cam.u0, cam.v0 = k.px, k.py, k.u0, k.v0
        cam.width_px, cam.height_px = float(k.width), float(k.height)
        t.n_points = len(self.o_points)
        for i, o_p in enumerate(self.o_points):
            t.o_p_points_m[i][:] = [float(v) for v in o_p]
        self.template = t

    def observe(self, f_m_c: np.ndarray) -> "wire.SensorSample":
        """A `SensorSample` of the view from `f_m_c`: camera, points, model and
        cMo filled (not seq/stamps). Vectorised: the cycle budget is 1 ms."""
        out = wire.SensorSample.from_buffer_copy(self.template)
        c_m_o = inverse(f_m_c) @ self.f_m_o
        c_p = self.o_points @ c_m_o[:3, :3].T + c_m_o[:3, 3]
        n = len(c_p)
        pts = np.frombuffer(out, dtype=POINT_DTYPE, count=n, offset=wire.SensorSample.points.offset)
        z = c_p[:, 2]
        front = z != 0.0
        safe_z = np.where(front, z, 1.0)
        x, y = c_p[:, 0] / safe_z, c_p[:, 1] / safe_z
        k = self.k
        u, v = k.u0 + k.px * x, k.v0 + k.py * y
        pts["x"] = np.where(front, x, 0.0)
        pts["y"] = np.where(front, y, 0.0)
        pts["u_px"] = np.where(front, u, 0.0)
        pts["v_px"] = np.where(front, v, 0.0)
        pts["z_m"] = np.where(front, z, 0.0)
        inside = (u >= -0.5) & (u < k.width - 0.5) & (v >= -0.5) & (v < k.height - 0.5)
        pts["visible"] = front & (z > 0) & inside
        out.c_t_o_m[:] = [float(k) for k in c_m_o[:3, 3]]
        out.c_thetau_o_rad[:] = [float(k) for k in thetau(c_m_o[:3, :3])]
        return out
