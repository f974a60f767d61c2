"""A test plant built only on the `servod` package: a 6-joint fake arm
(integrates the commanded velocity) whose camera sees a fixed 4-point square
0.65 m ahead, off the desired view, so that servod has something to servo.
`--nan-at S --nan-for D` publishes NaN joint positions in that window.

    python python/tests/static_driver.py NAMESPACE [--nan-at S] [--nan-for D]
"""

import argparse
import math
import signal
import time

import numpy as np

from servod import Driver, transport, wire

N = 6
Q0 = np.array([0.0, -1.2, 2.7, 0.0, 1.0, 0.0])  # viper-sim's default pose
# The Viper s850's hard limits (servod refuses a plant that widens its
# model's limits: `model-mismatch`).
Q_MIN = np.radians([-170.0, -190.0, -29.0, -190.0, -120.0, -360.0])
Q_MAX = np.radians([170.0, 45.0, 256.0, 190.0, 120.0, 360.0])
PX, PY, U0, V0, W, H = 868.0, 869.0, 314.8, 254.1, 640.0, 480.0
SQUARE = [(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)]
C_T_O = (0.03, 0.02, 0.65)


def sensor(stamp_ns: int) -> "wire.SensorSample":
    s = wire.SensorSample(stamp_ns=stamp_ns, n_points=len(SQUARE))
    c = s.camera
    c.px, c.py, c.u0, c.v0, c.width_px, c.height_px = PX, PY, U0, V0, W, H
    for i, (ox, oy) in enumerate(SQUARE):
        X, Y, Z = ox + C_T_O[0], oy + C_T_O[1], C_T_O[2]
        p = s.points[i]
        p.x, p.y, p.z_m = X / Z, Y / Z, Z
        p.u_px, p.v_px, p.visible = U0 + PX * p.x, V0 + PY * p.y, 1
        s.o_p_points_m[i][0], s.o_p_points_m[i][1] = ox, oy
    s.c_t_o_m[0], s.c_t_o_m[1], s.c_t_o_m[2] = C_T_O
    return s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("namespace")
    ap.add_argument("--nan-at", type=float)
    ap.add_argument("--nan-for", type=float, default=1.0)
    args = ap.parse_args()
    drv = Driver(args.namespace, N, Q_MIN, Q_MAX, robot=int(wire.RobotCode.VIPER_S850))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    q = Q0.copy()
    start = transport.now_ns()
    period = 0.001
    next_t = time.monotonic()
    while not stop:
        dq = drv.command_dq()
        q = np.clip(q + dq * period, Q_MIN, Q_MAX)
        now = transport.now_ns()
        js = drv.joint_state(q, dq, now)
        t = (now - start) * 1e-9
        if args.nan_at is not None and args.nan_at <= t < args.nan_at + args.nan_for:
            js.q[0] = math.nan
        drv.publish(js, sensor(now))
        drv.serve_requests()
        next_t += period
        time.sleep(max(0.0, next_t - time.monotonic()))


if __name__ == "__main__":
    main()
