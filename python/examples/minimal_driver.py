"""A servod plant driver in 30 lines: replace the three `arm_*` / `camera_*`
functions with your SDK's calls (here a fake Panda that integrates velocity
and a camera that sees nothing). Run: python minimal_driver.py NAMESPACE"""
import sys, time
import numpy as np
from servod import Driver, transport, wire

PERIOD = 0.001                                # 1 kHz; the Panda's hard limits, rad:
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
q = (Q_MIN + Q_MAX) / 2                       # fake arm state
def arm_read():            return q.copy()    # encoders, rad
def arm_send(dq):          q[:] = np.clip(q + dq * PERIOD, Q_MIN, Q_MAX)
def camera_observe(s):                        # intrinsics (px); detections go in s.points
    s.camera, s.n_points = wire.CameraIntrinsics(800.0, 800.0, 320.0, 240.0, 640.0, 480.0), 0

drv = Driver(sys.argv[1] if len(sys.argv) > 1 else "servod", len(q), Q_MIN, Q_MAX,
             robot=int(wire.RobotCode.URDF))  # servod --robot urdf:robots/panda/panda.urdf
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
