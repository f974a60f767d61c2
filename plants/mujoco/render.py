"""The flange camera's image: MuJoCo's offscreen renderer on the Panda in a
lit scene with the target as a textured AprilTag 36h11 board.

The board is the plant's target (scene.py): the tag's black border is the
0.2 m square whose corners are the exact features, at the same pose f_M_o,
so detected corners and projected points agree (tag corner order, counter-
clockwise on screen from the tag's bottom-left, is target points 3, 2, 1, 0).
The render model is panda.xml with the board and lights added (MjSpec) and
its own MjData: the physics model is not touched. Intrinsics: scene.Intrinsics
(from the camera's fovy and the resolution; pixel-centre convention there).

An image is a function of the joint positions, the frame index and the
options only (noise is drawn from a generator seeded by (seed, index)): the
same run renders the same bytes, as `--lockstep` asks.

Benchmark (ms per frame, the command plants/mujoco/README.md quotes):

    python plants/mujoco/render.py --gl egl --frames 200
    python plants/mujoco/render.py --gl osmesa --frames 200 --png view.png
"""

import argparse
import json
import math
import pathlib
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import gl_backend  # noqa: E402

#: Image encodings (the image payload's names).
ENCODINGS = ("mono8", "rgb8")
#: White cells of board around the tag's own 1-cell white border.
BOARD_MARGIN_CELLS = 2
#: Texels per tag cell (a 14-cell board: 896 × 896 texels).
TEXELS_PER_CELL = 64


class Options:
    """What the camera makes: size, rate, latency, noise."""

    def __init__(self, width=640, height=480, fps=30.0, latency_s=0.020, noise_std=0.0, encoding="mono8", seed=1):
        if not (isinstance(width, int) and isinstance(height, int) and 0 < width <= 4096 and 0 < height <= 4096):
            raise ValueError(f"--resolution {width}x{height}: 1 to 4096 px each way")
        if not (math.isfinite(fps) and 0 < fps <= 1000):
            raise ValueError(f"--fps {fps}: a rate in (0, 1000] Hz")
        if not (math.isfinite(latency_s) and 0 <= latency_s < 1.0):
            raise ValueError(f"--latency-ms {latency_s * 1e3}: 0 to 1000 ms")
        if not (math.isfinite(noise_std) and 0 <= noise_std <= 255):
            raise ValueError(f"--noise {noise_std}: a standard deviation of 0 to 255 grey levels")
        if encoding not in ENCODINGS:
            raise ValueError(f"--encoding {encoding}: use one of {ENCODINGS}")
        self.width, self.height, self.fps = width, height, fps
        self.latency_s, self.noise_std, self.encoding, self.seed = latency_s, noise_std, encoding, seed

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.fps)


def parse_resolution(text: str):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: WIDTHxHEIGHT, e.g. 640x480") from None
    return w, h


def board_spec(spec, f_m_o, scene, tag36h11):
    """Adds the lights and the tag board at f_M_o (world = base frame) to `spec`."""
    import mujoco
    import numpy as np

    cell_m = scene.TARGET_SIZE_M / tag36h11.WIDTH_AT_BORDER
    grey = tag36h11.board_image(BOARD_MARGIN_CELLS, TEXELS_PER_CELL)
    # The texture's rows run along the plane's −y (MuJoCo draws row 0 at +y):
    # with the plane's frame o·Rx(π), row 0 lands at the target's −y, the top
    # of the tag as the camera sees it facing the target.
    tex = spec.add_texture(name="tag36h11", type=mujoco.mjtTexture.mjTEXTURE_2D)
    tex.width, tex.height, tex.nchannel = grey.shape[1], grey.shape[0], 3
    tex.data = np.repeat(grey[:, :, None], 3, axis=2).tobytes()
    mat = spec.add_material(name="tag_board", rgba=[1, 1, 1, 1], specular=0.0, shininess=0.0, reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "tag36h11"
    mat.texrepeat = [1, 1]
    mat.texuniform = False

    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(f_m_o[:3, :3]).reshape(9))
    board = spec.worldbody.add_body(name="target_board", pos=f_m_o[:3, 3].tolist(), quat=quat.tolist())
    half = cell_m * (tag36h11.TOTAL_WIDTH + 2 * BOARD_MARGIN_CELLS) / 2
    board.add_geom(
        name="tag_board",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[half, half, 0.01],
        quat=[0.0, 1.0, 0.0, 0.0],  # Rx(π): the plane's +z (its lit face) towards the camera (−z_o)
        material="tag_board",
        contype=0,
        conaffinity=0,
    )
    # Light: a head light on the camera and a soft light from above, no shadows
    # (the arm would shade the board) and no specular highlights on the board.
    vis = spec.visual.headlight
    vis.ambient, vis.diffuse, vis.specular = [0.3, 0.3, 0.3], [0.35, 0.35, 0.35], [0.0, 0.0, 0.0]
    spec.worldbody.add_light(
        name="overhead", pos=[0.0, 0.0, 2.5], dir=[0.0, 0.0, -1.0], diffuse=[0.25, 0.25, 0.25], castshadow=False
    )
    spec.worldbody.add_light(
        name="fill", pos=[1.5, 0.0, 1.5], dir=[-0.7, 0.0, -0.7], diffuse=[0.15, 0.15, 0.15], castshadow=False
    )


class FlangeCamera:
    """The renderer of the flange camera; `render(qpos, index)` → image."""

    def __init__(self, model_path, f_m_o, options: Options):
        import mujoco
        import numpy as np

        import scene
        import tag36h11

        spec = mujoco.MjSpec.from_file(str(model_path))
        board_spec(spec, f_m_o, scene, tag36h11)
        spec.visual.global_.offwidth = options.width
        spec.visual.global_.offheight = options.height
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.options = options
        self.camera = self.model.camera(scene.CAMERA_NAME).id
        self.intrinsics = scene.Intrinsics(float(self.model.cam_fovy[self.camera]), options.width, options.height)
        self.renderer = mujoco.Renderer(self.model, options.height, options.width)
        self._rgb = np.empty((options.height, options.width, 3), dtype=np.uint8)
        self._mujoco, self._np = mujoco, np

    def render(self, qpos, index: int):
        """The image at joint positions `qpos` (frame `index` seeds the noise):
        (h, w) uint8 for mono8, (h, w, 3) for rgb8."""
        mj, np = self._mujoco, self._np
        self.data.qpos[: len(qpos)] = qpos
        mj.mj_kinematics(self.model, self.data)
        mj.mj_camlight(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.camera)
        rgb = self.renderer.render(out=self._rgb)
        if self.options.encoding == "mono8":
            # BT.601 luma in integers: the same bytes on every machine.
            w = rgb.astype(np.uint16)
            img = ((77 * w[..., 0] + 150 * w[..., 1] + 29 * w[..., 2] + 128) >> 8).astype(np.uint8)
        else:
            img = rgb.copy()
        if self.options.noise_std > 0:
            rng = np.random.default_rng((self.options.seed, index))
            noisy = img + rng.normal(0.0, self.options.noise_std, img.shape)
            img = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        return img

    def close(self) -> None:
        """Frees the GL context now (MuJoCo's `__del__` at exit is noisy)."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None


def bench(argv=None):
    ap = argparse.ArgumentParser(description="Render time of the flange camera, ms per frame.")
    ap.add_argument("--gl", default="auto", choices=("auto",) + gl_backend.BACKENDS)
    ap.add_argument("--resolution", type=parse_resolution, default=(640, 480), metavar="WxH")
    ap.add_argument("--encoding", default="mono8", choices=ENCODINGS)
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--png", metavar="FILE", help="write the first frame here")
    ap.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    args = ap.parse_args(argv)
    backend = gl_backend.select(args.gl)
    import numpy as np

    import plant  # the Panda at its start pose and the target placed from it

    panda = plant.Panda(1e-3, args.resolution)
    cam = FlangeCamera(plant.MODEL, panda.scene.f_m_o, Options(*args.resolution, encoding=args.encoding))
    q = panda.data.qpos[: panda.n].copy()
    first = cam.render(q, 0)
    if args.png:
        import png

        png.write(args.png, first)
    times = []
    for i in range(args.frames):
        t = time.perf_counter_ns()
        cam.render(q + 1e-4 * math.sin(i), i)
        times.append(time.perf_counter_ns() - t)
    cam.close()
    ms = np.array(times) / 1e6
    w, h = args.resolution
    figures = {
        "gl": backend,
        "width": w,
        "height": h,
        "encoding": args.encoding,
        "frames": args.frames,
        "ms_per_frame": {"median": float(np.median(ms)), "p90": float(np.percentile(ms, 90)), "max": float(ms.max())},
        "mean_grey": float(first.mean()),
    }
    if args.json:
        print(json.dumps(figures))
        return
    print(
        f"render {backend} {w}x{h} {args.encoding}: {args.frames} frames, ms/frame "
        f"median {np.median(ms):.2f} p90 {np.percentile(ms, 90):.2f} max {ms.max():.2f} "
        f"(mean grey {first.mean():.0f})"
    )


if __name__ == "__main__":
    bench()
