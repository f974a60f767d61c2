"""A servod plant driver in 30 lines: replace the three `arm_*` / `camera_*`
functions with your SDK's calls (here a fake arm that integrates velocity
and a camera that sees nothing). Run: python minimal_driver.py NAMESPACE"""
import sys, time
import numpy as np
from servod import Driver, transport, wire

N, PERIOD = 7, 0.001
Q_MIN, Q_MAX = np.full(N, -2.8), np.full(N, 2.8)
q = np.zeros(N)                               # fake arm state

def arm_read():            return q.copy()    # encoders, rad
def arm_send(dq):          q[:] = np.clip(q + dq * PERIOD, Q_MIN, Q_MAX)
def camera_observe(s):     s.n_points = 0     # fill s.points / s.camera here

drv = Driver(sys.argv[1] if len(sys.argv) > 1 else "servod", N, Q_MIN, Q_MAX,
             robot=int(wire.RobotCode.URDF) if hasattr(wire.RobotCode, "URDF") else 0)
next_t = time.monotonic()
while True:
    dq = drv.command_dq()                     # newest valid command; 0 on watchdog
    arm_send(dq)
    now = transport.now_ns()
    js = drv.joint_state(arm_read(), dq, now)
    s = wire.SensorSample(stamp_ns=now)
    camera_observe(s)
    drv.publish(js, s)                        # joint state + sensor + sample_event
    drv.serve_requests()                      # plant_control: status, stop, e-stop
    next_t += PERIOD
    time.sleep(max(0.0, next_t - time.monotonic()))
