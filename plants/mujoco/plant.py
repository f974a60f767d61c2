"""servod's MuJoCo plant: a Franka Panda in MuJoCo, driven over iceoryx2
exactly as viper-sim is, written only against the plant contract (the
`servod` Python package).

Every cycle (1 ms by default) it takes the newest valid command (watchdog:
zero velocity when none is fresher than `--watchdog-ms`), runs the joint
velocity servo (servo.py: torques for MuJoCo's dynamics), steps the
physics, and publishes the joint state and the camera's view of the target
(scene.py) of the same instant, then notifies `sample_event`.

    python plants/mujoco/plant.py --namespace servod             # real time
    python plants/mujoco/plant.py --namespace servod --lockstep  # simulated time

With `--lockstep` it publishes sample k, waits for the command computed
from it (republishing every 5 ms), then steps exactly one period: runs are
reproducible whatever the machine load, as with `viper-sim --lockstep`.
`--stats` prints, on exit, the plant's cycle period, overrun (lateness
after the deadline) and work time and the command latency (p50 … max);
`--stats-out FILE` writes them with the run's other figures as JSON.

`--render on` renders the flange camera (render.py, camera.py) and publishes
its frames on `<namespace>/image`; see README.md for the camera's options.
"""

import argparse
import ctypes
import gc
import json
import math
import os
import pathlib
import signal
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import gl_backend  # noqa: E402


def _select_gl(argv) -> str | None:
    """The GL backend, chosen before mujoco is imported (`--render on` only)."""
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--render", default="off")
    pre.add_argument("--gl", default="auto")
    known, _ = pre.parse_known_args(argv)
    return gl_backend.select(known.gl) if known.render == "on" else None


GL = _select_gl(sys.argv[1:]) if __name__ == "__main__" else None

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import camera  # noqa: E402
import render  # noqa: E402
import scene  # noqa: E402
import servo  # noqa: E402
from servod import Driver, transport, wire  # noqa: E402

MODEL = HERE / "panda" / "panda.xml"
REPUBLISH_NS = 5_000_000


def robot_code(name: str) -> int:
    try:
        return int(wire.RobotCode[name.upper()])
    except KeyError:
        raise SystemExit(f"--robot-code {name}: use one of {[c.name.lower() for c in wire.RobotCode]}") from None


class Panda:
    """The MuJoCo model, its servo and camera, and the samples they make."""

    def __init__(self, period_s: float, resolution=(scene.WIDTH, scene.HEIGHT)):
        self.model = mujoco.MjModel.from_xml_path(str(MODEL))
        self.data = mujoco.MjData(self.model)
        self.n = self.model.njnt
        self.substeps = max(1, round(period_s / self.model.opt.timestep))
        self.q_min = self.model.jnt_range[:, 0].copy()
        self.q_max = self.model.jnt_range[:, 1].copy()
        # URDF speed limits, kept by make_model.py as a custom numeric.
        self.dq_max = self.model.numeric("dq_max").data.copy()
        tau_max = self.model.actuator_ctrlrange[:, 1].copy()
        self.servo = servo.VelocityServo(self.model, self.q_min, self.q_max, self.dq_max, tau_max)
        self.cam = self.model.camera(scene.CAMERA_NAME).id
        self.flange = self.model.body(scene.FLANGE_BODY).id
        self.teleport(np.array(scene.Q0_RAD))
        # The exact features see through the rendered image's intrinsics.
        k = scene.Intrinsics(float(self.model.cam_fovy[self.cam]), *resolution)
        self.scene = scene.Scene(self.f_m_c(), k)
        self.sim_time_ns = 0
        self.last_reference = np.zeros(self.n)
        #: Publish the exact features on `sensor` (off while a detector does).
        self.publish_exact = True

    def teleport(self, q):
        self.data.qpos[: self.n] = q
        self.data.qvel[:] = 0.0
        self.servo.reset()
        mujoco.mj_forward(self.model, self.data)

    def f_m_c(self) -> np.ndarray:
        """Camera pose (vision convention) in the base frame, from MuJoCo's camera."""
        f_m_j = np.eye(4)
        f_m_j[:3, :3] = self.data.cam_xmat[self.cam].reshape(3, 3)
        f_m_j[:3, 3] = self.data.cam_xpos[self.cam]
        return f_m_j @ scene.C_M_J

    def step(self, dq_cmd, dt: float):
        q = self.data.qpos[: self.n].copy()
        ref = self.servo.reference(dq_cmd, q)
        self.last_reference = ref
        for _ in range(self.substeps):
            self.data.ctrl[:] = self.servo.torque(self.data, ref, self.model.opt.timestep)
            mujoco.mj_step(self.model, self.data)
        self.sim_time_ns += round(dt * 1e9)

    def sensor_out(self, s):
        """The sensor sample to publish: None when a vision front end makes them."""
        return s if self.publish_exact else None

    def samples(self, drv: Driver, stamp_ns: int):
        js = drv.joint_state(
            self.data.qpos[: self.n],
            self.data.qvel[: self.n],
            stamp_ns,
            self.sim_time_ns,
            self.servo.limit_flags,
        )
        if self.servo.limit_hit:
            js.plant_flags |= int(wire.PlantFlag.LIMIT_HIT)
        s = self.scene.observe(self.f_m_c())
        s.stamp_ns = stamp_ns
        return js, s


class Histogram:
    """Durations (ns) in 1 µs bins up to 200 ms, the rest in one overflow
    bin: bounded memory however long the run, an exact count and max."""

    BIN_NS = 1_000
    BINS = 200_000

    def __init__(self):
        self.bins = np.zeros(self.BINS + 1, dtype=np.int64)
        self.count = 0
        self.total_ns = 0
        self.max_ns = 0

    def add(self, ns: int) -> None:
        self.bins[min(ns // self.BIN_NS, self.BINS)] += 1
        self.count += 1
        self.total_ns += ns
        if ns > self.max_ns:
            self.max_ns = ns

    def quantile_ns(self, p: float) -> int:
        """Upper edge of the bin holding the p-quantile (the max beyond the bins)."""
        rank = max(1, math.ceil(p * self.count))
        i = int(np.searchsorted(np.cumsum(self.bins), rank))
        return self.max_ns if i >= self.BINS else min(self.max_ns, (i + 1) * self.BIN_NS)

    def summary(self) -> dict:
        if self.count == 0:
            return {"count": 0}
        out = {"count": self.count, "mean_ns": self.total_ns / self.count}
        for name, p in QUANTILES:
            out[f"{name}_ns"] = self.quantile_ns(p)
        out["max_ns"] = self.max_ns
        return out


QUANTILES = (("p50", 0.5), ("p90", 0.9), ("p99", 0.99), ("p999", 0.999))


class Stats:
    """The plant's own timing, all on CLOCK_MONOTONIC (`time.monotonic_ns`,
    the clock of the wire's stamps): the cycle period (start to start), the
    overrun (how late a cycle starts after its deadline), the work (Python
    and MuJoCo time of one cycle), the command latency (arrival of a new
    command − the `joint_stamp_ns` it answers), and the velocity servo's
    tracking (measured − reference joint velocity after each step)."""

    def __init__(self, period_ns: int):
        self.period_ns = period_ns
        self.period = Histogram()
        self.overrun = Histogram()
        self.work = Histogram()
        self.latency = Histogram()
        self.missed = 0
        self.cycles = 0
        self.tracking_max_rad_s = 0.0
        self.reference_max_rad_s = 0.0
        self.gc_pause = Histogram()
        self._gc_start = None

    def on_gc(self, phase: str, info: dict) -> None:
        """`gc.callbacks` hook: the duration of each cyclic-collector pass."""
        if phase == "start":
            self._gc_start = transport.now_ns()
        elif self._gc_start is not None:
            self.gc_pause.add(transport.now_ns() - self._gc_start)
            self._gc_start = None

    def track(self, reference, measured) -> None:
        self.reference_max_rad_s = max(self.reference_max_rad_s, float(np.max(np.abs(reference))))
        self.tracking_max_rad_s = max(self.tracking_max_rad_s, float(np.max(np.abs(measured - reference))))

    def report(self, drv: Driver, panda: "Panda") -> dict:
        return {
            "format": "mujoco-plant-run/2",
            "period_ns": self.period_ns,
            "cycles": self.cycles,
            "sim_time_ns": panda.sim_time_ns,
            "cycle_period_ns": self.period.summary(),
            "overrun_ns": self.overrun.summary(),
            "work_ns": self.work.summary(),
            "command_latency_ns": self.latency.summary(),
            "missed_cycles": self.missed,
            "gc_pause_ns": self.gc_pause.summary(),
            "velocity_tracking": {
                "reference_max_rad_s": self.reference_max_rad_s,
                "error_max_rad_s": self.tracking_max_rad_s,
            },
            "commands_applied": drv.commands_applied,
            "commands_refused": drv.commands_refused,
            "last_refusal": drv.last_refusal,
            "watchdog_trips": drv.watchdog.trips,
            "q_rad": panda.data.qpos[: panda.n].tolist(),
        }

    def table(self) -> str:
        """The report for a terminal, µs."""
        rows = [("cycle period", self.period), ("overrun", self.overrun), ("work", self.work)]
        rows += [("command latency", self.latency), ("gc pause", self.gc_pause)]
        head = f"{'µs':<16}" + "".join(f"{n:>9}" for n, _ in QUANTILES) + f"{'max':>9}{'count':>9}"
        lines = [
            f"mujoco-plant: {self.cycles} cycles of {self.period_ns / 1e6:g} ms, {self.missed} missed",
            head,
        ]
        for name, h in rows:
            if h.count == 0:
                continue
            vals = [h.quantile_ns(p) for _, p in QUANTILES] + [h.max_ns]
            lines.append(f"{name:<16}" + "".join(f"{v / 1e3:>9.0f}" for v in vals) + f"{h.count:>9}")
        return "\n".join(lines)


class NanWindow:
    """Test fault: publish NaN joint positions from `at_s` for `for_s` (wall time)."""

    def __init__(self, at_s, for_s):
        start = transport.now_ns()
        self.begin = None if at_s is None else start + round(at_s * 1e9)
        self.end = None if at_s is None else self.begin + round(for_s * 1e9)

    def apply(self, js, now_ns):
        if self.begin is not None and self.begin <= now_ns < self.end:
            js.q[0] = math.nan


def run_realtime(panda: Panda, drv: Driver, period_ns: int, stop, end_ns, stats: Stats, nan: NanWindow, cam=None):
    """Cycles on absolute deadlines (a late cycle never pushes the next one
    back; deadlines already missed are skipped and counted)."""
    clock = transport.now_ns
    next_ns = clock()
    prev_start = None
    last_cmd_seq = 0
    while not stop() and (end_ns is None or clock() < end_ns):
        start = clock()
        stats.overrun.add(max(0, start - next_ns))
        if prev_start is not None:
            stats.period.add(start - prev_start)
        prev_start = start
        dq = drv.command_dq(start)
        cmd = drv.latest
        if cmd is not None and cmd.seq != last_cmd_seq:
            last_cmd_seq = cmd.seq
            if cmd.joint_stamp_ns:
                stats.latency.add(start - cmd.joint_stamp_ns)
        cycle(panda, drv, dq, period_ns, stats, nan, cam)
        drv.serve_requests(panda.teleport, lambda: panda.samples(drv, clock())[0])
        stats.work.add(clock() - start)
        next_ns += period_ns
        now = clock()
        skipped = max(0, now - next_ns) // period_ns
        if skipped:
            # Whole periods gone by: those cycles are lost, the next one runs late.
            stats.missed += int(skipped)
            next_ns += skipped * period_ns
        time.sleep(max(0.0, (next_ns - now) * 1e-9))


def cycle(panda: Panda, drv: Driver, dq, period_ns: int, stats: Stats, nan=None, cam=None):
    """Steps one period at `dq` and publishes the samples of the new instant
    (and the camera's frame when one is due); returns (seq, joint state,
    sensor sample)."""
    panda.step(dq, period_ns * 1e-9)
    stats.track(panda.last_reference, panda.data.qvel[: panda.n])
    stats.cycles += 1
    js, s = panda.samples(drv, transport.now_ns())
    if nan is not None:
        nan.apply(js, js.stamp_ns)
    seq = drv.publish(js, panda.sensor_out(s))
    if cam is not None:
        cam.after_publish(panda.data.qpos[: panda.n], js, s, panda.sim_time_ns)
    return seq, js, s


def run_lockstep(panda: Panda, drv: Driver, period_ns: int, stop, end_sim_ns, stats: Stats, cam=None):
    """Publishes sample k, waits for the command of `joint_seq == k`
    (republishing sample k every 5 ms), then steps exactly one period."""
    drv.flags |= int(wire.PlantFlag.LOCKSTEP)
    js, s = panda.samples(drv, transport.now_ns())
    seq = drv.publish(js, panda.sensor_out(s))
    if cam is not None:
        cam.after_publish(panda.data.qpos[: panda.n], js, s, panda.sim_time_ns)
    sent_ns = transport.now_ns()
    while not stop() and (end_sim_ns is None or panda.sim_time_ns < end_sim_ns):
        cmd = drv.poll_commands()
        if cmd is None or cmd.joint_seq != seq:
            if drv.serve_requests(panda.teleport, lambda: panda.samples(drv, transport.now_ns())[0]):
                js, s = panda.samples(drv, transport.now_ns())
                seq = drv.publish(js, panda.sensor_out(s))
                sent_ns = transport.now_ns()
            elif transport.now_ns() - sent_ns > REPUBLISH_NS:
                js.stamp_ns = s.stamp_ns = transport.now_ns()
                drv.republish(js, panda.sensor_out(s))
                sent_ns = transport.now_ns()
            drv.wait_command_event(0.0005)
            continue
        start = transport.now_ns()
        stats.latency.add(start - cmd.joint_stamp_ns)
        moving = drv.state == wire.PlantState.VELOCITY_CONTROL
        dq = np.array(cmd.dq[: panda.n]) if moving else np.zeros(panda.n)
        seq, js, s = cycle(panda, drv, dq, period_ns, stats, cam=cam)
        sent_ns = transport.now_ns()
        stats.work.add(sent_ns - start)


def realtime_setup(priority, lock_memory: bool) -> None:
    """SCHED_FIFO and mlockall as servod's `--rt-priority` / `--lock-memory`;
    a refusal (no CAP_SYS_NICE / CAP_IPC_LOCK) is a warning, not an error."""
    if priority is not None:
        if not 1 <= priority <= 99:
            raise SystemExit("--rt-priority must be 1..=99")
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as e:
            print(f"mujoco-plant: warning: SCHED_FIFO {priority} refused ({e})", file=sys.stderr)
    if lock_memory:
        libc = ctypes.CDLL(None, use_errno=True)
        mcl_current, mcl_future = 1, 2
        if libc.mlockall(mcl_current | mcl_future) != 0:
            err = os.strerror(ctypes.get_errno())
            print(f"mujoco-plant: warning: mlockall refused ({err})", file=sys.stderr)


def add_camera_args(ap) -> None:
    g = ap.add_argument_group("camera (render.py, camera.py)")
    g.add_argument("--render", choices=("off", "on"), default="off", help="render the flange camera's image")
    g.add_argument("--gl", choices=("auto",) + gl_backend.BACKENDS, default="auto", help="OpenGL: EGL, else OSMesa")
    g.add_argument("--resolution", type=render.parse_resolution, default=(scene.WIDTH, scene.HEIGHT), metavar="WxH")
    g.add_argument("--fps", type=float, default=30.0, help="frame rate, Hz")
    g.add_argument("--latency-ms", type=float, default=20.0, help="exposure → publication, ms")
    g.add_argument("--noise", type=float, default=0.0, metavar="SIGMA", help="Gaussian image noise, grey levels")
    g.add_argument("--encoding", choices=render.ENCODINGS, default="mono8")
    g.add_argument("--seed", type=int, default=1, help="seed of the image noise")
    g.add_argument("--frames-out", metavar="DIR", help="also write each frame as PNG with frames.jsonl")
    g.add_argument("--image-service", choices=("on", "off"), default="on", help="publish frames on <ns>/image")
    g.add_argument(
        "--exact-features",
        action="store_true",
        help="with --render on, publish the exact SensorSamples too (without: servod-vision makes them)",
    )


def camera_options(args) -> "render.Options":
    try:
        w, h = args.resolution
        return render.Options(w, h, args.fps, args.latency_ms * 1e-3, args.noise, args.encoding, args.seed)
    except ValueError as e:
        raise SystemExit(f"mujoco-plant: {e}") from None


def start_camera(args, options, panda: Panda):
    """The camera's loop part (`--render on`), or None."""
    if args.render != "on":
        if args.frames_out:
            raise SystemExit("mujoco-plant: --frames-out needs --render on")
        return None
    if GL is None:
        raise SystemExit("mujoco-plant: --render on: no GL backend selected (run plant.py as a program)")

    def make_renderer():
        return render.FlangeCamera(MODEL, panda.scene.f_m_o, options)

    def make_sinks():
        sinks = []
        if args.image_service == "on":
            sinks.append(camera.ImageSink(args.namespace, panda.scene.k))
        if args.frames_out:
            sinks.append(camera.FramesOut(args.frames_out))
        return sinks

    if args.lockstep:
        return camera.InlineCamera(make_renderer, make_sinks, options, GL)
    return camera.ThreadedCamera(make_renderer, make_sinks, options, GL, panda.scene.k)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--namespace", default="servod")
    ap.add_argument("--period-ms", type=float, default=1.0, help="control period (1.0 = 1 kHz)")
    ap.add_argument("--watchdog-ms", type=float, default=10.0)
    ap.add_argument("--lockstep", action="store_true")
    ap.add_argument("--duration", type=float, help="stop after this many seconds (simulated in lockstep)")
    ap.add_argument("--robot-code", default="urdf", help="RobotCode carried in JointState")
    ap.add_argument("--publish-nan-at", type=float, metavar="S", help="test fault: NaN joint positions from S s on")
    ap.add_argument("--publish-nan-for", type=float, default=1.0, metavar="S", help="… for this long")
    ap.add_argument("--stats", action="store_true", help="print the cycle timing table to stderr on exit")
    ap.add_argument("--stats-out", metavar="FILE", help="write the run's figures (JSON) here on exit")
    ap.add_argument("--rt-priority", type=int, metavar="N", help="SCHED_FIFO priority 1..=99 (refused: a warning)")
    ap.add_argument("--lock-memory", action="store_true", help="mlockall before the loop (refused: a warning)")
    ap.add_argument(
        "--no-gc",
        action="store_true",
        help="freeze and disable Python's cyclic garbage collector after set-up (no collector pauses)",
    )
    add_camera_args(ap)
    args = ap.parse_args(argv)
    if not (args.period_ms > 0 and math.isfinite(args.period_ms)):
        raise SystemExit("--period-ms must be a positive number")
    period_ns = round(args.period_ms * 1e6)
    cam_options = camera_options(args)
    panda = Panda(period_ns * 1e-9, (cam_options.width, cam_options.height))
    drv = Driver(
        args.namespace,
        panda.n,
        panda.q_min,
        panda.q_max,
        robot=robot_code(args.robot_code),
        watchdog_s=args.watchdog_ms * 1e-3,
        node_name="mujoco-plant",
    )
    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.append(True))
    stats = Stats(period_ns)
    if args.no_gc:
        gc.collect()
        gc.freeze()
        gc.disable()
    else:
        gc.callbacks.append(stats.on_gc)
    end = None if args.duration is None else round(args.duration * 1e9)
    realtime_setup(args.rt_priority, args.lock_memory)
    cam = start_camera(args, cam_options, panda)
    panda.publish_exact = cam is None or args.exact_features
    print(f"mujoco-plant: Panda, {panda.n} joints, namespace {args.namespace}", file=sys.stderr, flush=True)
    if args.lockstep:
        run_lockstep(panda, drv, period_ns, lambda: bool(stopping), end, stats, cam)
    else:
        run_realtime(
            panda,
            drv,
            period_ns,
            lambda: bool(stopping),
            None if end is None else transport.now_ns() + end,
            stats,
            NanWindow(args.publish_nan_at, args.publish_nan_for),
            cam,
        )
    report = stats.report(drv, panda)
    if cam is not None:
        cam.close()
        report["camera"] = cam.stats.report(cam)
        print(f"mujoco-plant: camera {json.dumps(report['camera'])}", file=sys.stderr, flush=True)
    if args.stats:
        print(stats.table(), file=sys.stderr, flush=True)
    if args.stats_out:
        pathlib.Path(args.stats_out).write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
