"""The joint velocity servo of the MuJoCo Panda: what a real drive does with
a velocity set-point, computed as torques for MuJoCo's rigid-body dynamics.

    τ = b(q, q̇) + M_ii ω (q̇* − q̇) + M_ii (ω²/4) ∫(q̇* − q̇) dt,   |τ_i| ≤ τ_max,i

b is MuJoCo's bias force (gravity and Coriolis: the gravity compensation a
Franka or UR drive runs itself), M_ii the joint's own inertia (diagonal of
the mass matrix, armature included) so that every joint gets the same
velocity bandwidth ω (a PI critically damped for ω), and the torque is
clamped to the URDF effort limit with the integrator frozen while clamped
(anti wind-up). The command is first saturated uniformly to the URDF speed
limits (direction kept, as viper-sim does) and zeroed towards a joint limit
the joint already reached.
"""

import numpy as np

from servod import wire

#: Velocity bandwidth of the drives, rad/s (1 kHz loop: ω·dt = 0.06).
BANDWIDTH_RAD_S = 60.0
#: A joint this close to a limit (rad) is "at" it: no motion further out.
AT_LIMIT_RAD = 1e-4


def saturate(dq, dq_max):
    """Uniform scaling: the largest |dq_i| / dq_max_i becomes ≤ 1."""
    dq = np.asarray(dq, dtype=float)
    ratio = np.max(np.abs(dq) / dq_max) if len(dq) else 0.0
    if ratio > 1.0:
        return dq / ratio, True
    return dq, False


class VelocityServo:
    def __init__(self, model, q_min, q_max, dq_max, tau_max):
        self.model = model
        self.n = len(q_min)
        self.q_min = np.asarray(q_min, dtype=float)
        self.q_max = np.asarray(q_max, dtype=float)
        self.dq_max = np.asarray(dq_max, dtype=float)
        self.tau_max = np.asarray(tau_max, dtype=float)
        self.integral = np.zeros(self.n)
        self.limit_flags = np.zeros(self.n, dtype=np.uint8)
        self.limit_hit = False

    def reset(self):
        self.integral[:] = 0.0

    def reference(self, dq_cmd, q):
        """The command after saturation and joint-limit stops, with the limit flags."""
        dq, saturated = saturate(dq_cmd, self.dq_max)
        dq = dq.copy()
        flags = np.zeros(self.n, dtype=np.uint8)
        if saturated:
            flags |= int(wire.Limit.SATURATED)
        low = q <= self.q_min + AT_LIMIT_RAD
        high = q >= self.q_max - AT_LIMIT_RAD
        stop = (low & (dq < 0)) | (high & (dq > 0))
        dq[stop] = 0.0
        flags[low] |= int(wire.Limit.AT_LOWER)
        flags[high] |= int(wire.Limit.AT_UPPER)
        self.limit_hit |= bool(np.any(low | high))
        self.limit_flags = flags
        return dq

    def torque(self, data, dq_ref, dt):
        """Torques for one step towards `dq_ref` (rad/s)."""
        n = self.n
        m_diag = data.qM[self.model.dof_Madr[:n]]
        err = dq_ref - data.qvel[:n]
        kp = m_diag * BANDWIDTH_RAD_S
        ki = m_diag * BANDWIDTH_RAD_S**2 / 4
        tau = data.qfrc_bias[:n] + kp * err + ki * (self.integral + err * dt)
        clamped = np.abs(tau) > self.tau_max
        self.integral[~clamped] += err[~clamped] * dt
        return np.clip(tau, -self.tau_max, self.tau_max)
