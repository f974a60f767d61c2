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
`--stats-out FILE` writes the cycle jitter and command latency on exit.
"""

import argparse
import json
import math
import pathlib
import signal
import sys
import time

import mujoco
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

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

    def __init__(self, period_s: float):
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
        self.scene = scene.Scene(self.f_m_c())
        self.sim_time_ns = 0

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
        for _ in range(self.substeps):
            self.data.ctrl[:] = self.servo.torque(self.data, ref, self.model.opt.timestep)
            mujoco.mj_step(self.model, self.data)
        self.sim_time_ns += round(dt * 1e9)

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
        s = wire.SensorSample()
        s.stamp_ns = stamp_ns
        self.scene.observe(self.f_m_c(), s)
        return js, s


class Stats:
    """Cycle wake-up lateness and command latency (arrival − joint_stamp_ns), ns."""

    def __init__(self):
        self.wake_late = []
        self.latency = []
        self.missed = 0

    def summary(self, values):
        if not values:
            return {"count": 0}
        v = np.sort(np.asarray(values, dtype=float))
        pick = lambda p: float(v[min(len(v) - 1, int(p * len(v)))])  # noqa: E731
        return {
            "count": len(v),
            "mean_ns": float(v.mean()),
            "p50_ns": pick(0.5),
            "p90_ns": pick(0.9),
            "p99_ns": pick(0.99),
            "p999_ns": pick(0.999),
            "max_ns": float(v[-1]),
        }

    def report(self, drv: Driver) -> dict:
        return {
            "format": "mujoco-plant-run/1",
            "wake_late_ns": self.summary(self.wake_late),
            "command_latency_ns": self.summary(self.latency),
            "missed_cycles": self.missed,
            "commands_applied": drv.commands_applied,
            "commands_refused": drv.commands_refused,
            "last_refusal": drv.last_refusal,
            "watchdog_trips": drv.watchdog.trips,
        }


class NanWindow:
    """Test fault: publish NaN joint positions from `at_s` for `for_s` (wall time)."""

    def __init__(self, at_s, for_s):
        start = transport.now_ns()
        self.begin = None if at_s is None else start + round(at_s * 1e9)
        self.end = None if at_s is None else self.begin + round(for_s * 1e9)

    def apply(self, js, now_ns):
        if self.begin is not None and self.begin <= now_ns < self.end:
            js.q[0] = math.nan


def run_realtime(panda: Panda, drv: Driver, period_ns: int, stop, end_ns, stats: Stats, nan: NanWindow):
    next_ns = transport.now_ns()
    last_cmd_seq = 0
    while not stop() and (end_ns is None or transport.now_ns() < end_ns):
        now = transport.now_ns()
        stats.wake_late.append(max(0, now - next_ns))
        dq = drv.command_dq(now)
        if drv._latest is not None and drv._latest.seq != last_cmd_seq:
            last_cmd_seq = drv._latest.seq
            if drv._latest.joint_stamp_ns:
                stats.latency.append(now - drv._latest.joint_stamp_ns)
        panda.step(dq, period_ns * 1e-9)
        js, s = panda.samples(drv, transport.now_ns())
        nan.apply(js, js.stamp_ns)
        drv.publish(js, s)
        drv.serve_requests(panda.teleport, lambda: panda.samples(drv, transport.now_ns())[0])
        next_ns += period_ns
        now = transport.now_ns()
        if now > next_ns:
            skipped = (now - next_ns) // period_ns
            stats.missed += int(skipped)
            next_ns += skipped * period_ns
        time.sleep(max(0.0, (next_ns - now) * 1e-9))


def run_lockstep(panda: Panda, drv: Driver, period_ns: int, stop, end_sim_ns, stats: Stats):
    drv.flags |= int(wire.PlantFlag.LOCKSTEP)
    js, s = panda.samples(drv, transport.now_ns())
    seq = drv.publish(js, s)
    sent_ns = transport.now_ns()
    while not stop() and (end_sim_ns is None or panda.sim_time_ns < end_sim_ns):
        cmd = drv.poll_commands()
        if cmd is None or cmd.joint_seq != seq:
            if drv.serve_requests(panda.teleport, lambda: panda.samples(drv, transport.now_ns())[0]):
                js, s = panda.samples(drv, transport.now_ns())
                seq = drv.publish(js, s)
                sent_ns = transport.now_ns()
            elif transport.now_ns() - sent_ns > REPUBLISH_NS:
                js.stamp_ns = s.stamp_ns = transport.now_ns()
                drv._joint_pub.send_copy(js)
                drv._sensor_pub.send_copy(s)
                drv._notifier.notify()
                sent_ns = transport.now_ns()
            drv.wait_command_event(0.0005)
            continue
        stats.latency.append(transport.now_ns() - cmd.joint_stamp_ns)
        dq = np.zeros(panda.n) if drv.state != wire.PlantState.VELOCITY_CONTROL else np.array(cmd.dq[: panda.n])
        panda.step(dq, period_ns * 1e-9)
        js, s = panda.samples(drv, transport.now_ns())
        seq = drv.publish(js, s)
        sent_ns = transport.now_ns()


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
    ap.add_argument("--stats-out", help="write the run's timing figures (JSON) here on exit")
    args = ap.parse_args(argv)
    if not (args.period_ms > 0 and math.isfinite(args.period_ms)):
        raise SystemExit("--period-ms must be a positive number")
    period_ns = round(args.period_ms * 1e6)
    panda = Panda(period_ns * 1e-9)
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
    stats = Stats()
    end = None if args.duration is None else round(args.duration * 1e9)
    print(f"mujoco-plant: Panda, {panda.n} joints, namespace {args.namespace}", file=sys.stderr, flush=True)
    if args.lockstep:
        run_lockstep(panda, drv, period_ns, lambda: bool(stopping), end, stats)
    else:
        run_realtime(
            panda,
            drv,
            period_ns,
            lambda: bool(stopping),
            None if end is None else transport.now_ns() + end,
            stats,
            NanWindow(args.publish_nan_at, args.publish_nan_for),
        )
    if args.stats_out:
        pathlib.Path(args.stats_out).write_text(json.dumps(stats.report(drv), indent=2) + "\n")


if __name__ == "__main__":
    main()
