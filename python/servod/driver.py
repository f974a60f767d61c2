"""The plant side of the contract: what a robot driver or a simulator runs.

A driver publishes a `JointState` and a `SensorSample` every cycle (the same
instant, the sensor's `joint_seq` naming the joint sample), notifies
`sample_event`, applies the newest valid `JointVelocityCommand`, and stops
the arm when commands stop coming (`Watchdog`). Commands that fail
validation (another format version, NaN or infinity) are refused: counted,
never applied.

    drv = Driver("servod", n_joints=7, q_min=..., q_max=...)
    while True:                             # every cycle (1 ms)
        dq = drv.command_dq()               # newest valid command; 0 on watchdog
        ...apply dq, read q...
        drv.publish(drv.joint_state(q, dq, transport.now_ns()), sensor)
        drv.serve_requests()                # plant_control

(`python/examples/minimal_driver.py` is that loop in 30 lines.)
"""

import math

import numpy as np

from . import transport, wire


class Watchdog:
    """Zero velocity when no fresh command arrived within `timeout_s`.

    `feed` on every applied command; `expired` is then checked every cycle.
    It starts expired: a plant never moves before its first command.
    """

    def __init__(self, timeout_s: float = 0.010):
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise ValueError("watchdog timeout must be a positive number of seconds")
        self.timeout_ns = int(timeout_s * 1e9)
        self.last_ns = None
        self.trips = 0
        self._tripped = True

    def feed(self, now_ns: int) -> None:
        self.last_ns = now_ns
        self._tripped = False

    def expired(self, now_ns: int) -> bool:
        late = self.last_ns is None or now_ns - self.last_ns > self.timeout_ns
        if late and not self._tripped:
            self.trips += 1
        self._tripped = late
        return late


def validate_command(cmd: "wire.JointVelocityCommand", n_joints: int) -> str | None:
    """Why a command must not be applied, or None when it may."""
    if cmd.format_version != wire.FORMAT_VERSION:
        return f"format version {cmd.format_version}, expected {wire.FORMAT_VERSION}"
    if not all(math.isfinite(v) for v in cmd.dq[:n_joints]):
        return "non-finite value in dq"
    return None


def validate_joint_state(js: "wire.JointState") -> str | None:
    """The checks servod applies to a `JointState` (`shm_types` validate)."""
    if js.format_version != wire.FORMAT_VERSION:
        return f"format version {js.format_version}, expected {wire.FORMAT_VERSION}"
    n = int(js.n_joints)
    if not 0 < n <= wire.MAX_JOINTS:
        return f"n_joints = {n} is beyond capacity"
    values = list(js.q) + list(js.dq) + list(js.q_min) + list(js.q_max)
    if not all(math.isfinite(v) for v in values):
        return "non-finite value in q/dq/q_min/q_max"
    if any(js.q_min[i] >= js.q_max[i] for i in range(n)):
        return "joint limits are not ordered"
    return None


class Driver:
    """The iceoryx2 ports of a plant on `namespace`, and its cycle bookkeeping."""

    def __init__(
        self,
        namespace: str,
        n_joints: int,
        q_min,
        q_max,
        robot: int = 0,
        watchdog_s: float = 0.010,
        node_name: str = "python-plant",
        serve_plant_control: bool = True,
    ):
        if not 0 < n_joints <= wire.MAX_JOINTS:
            raise ValueError(f"n_joints must be 1..={wire.MAX_JOINTS}")
        self.namespace = namespace
        self.n = n_joints
        self.robot = robot
        self.q_min = np.asarray(q_min, dtype=float)
        self.q_max = np.asarray(q_max, dtype=float)
        self._q_min_list = [float(v) for v in self.q_min[:n_joints]]
        self._q_max_list = [float(v) for v in self.q_max[:n_joints]]
        self.watchdog = Watchdog(watchdog_s)
        self.state = wire.PlantState.VELOCITY_CONTROL
        self.flags = 0
        self.seq = 0
        self.applied_command_seq = 0
        self.commands_applied = 0
        self.commands_refused = 0
        self.last_refusal = None
        self._latest = None
        self._last_joint = None
        self.node = transport.node(node_name)
        buf = wire.QOS["stream_buffer"]
        self._joint_pub = (
            transport.stream(self.node, namespace, "joint_state", wire.JointState, buf)
            .publisher_builder()
            .backpressure_strategy(transport.iox2.BackpressureStrategy.DiscardData)
            .create()
        )
        self._sensor_pub = (
            transport.stream(self.node, namespace, "sensor", wire.SensorSample, buf)
            .publisher_builder()
            .backpressure_strategy(transport.iox2.BackpressureStrategy.DiscardData)
            .create()
        )
        self._command_sub = (
            transport.stream(self.node, namespace, "joint_velocity", wire.JointVelocityCommand, buf)
            .subscriber_builder()
            .buffer_size(buf)
            .create()
        )
        self._notifier = transport.event(self.node, namespace, "sample_event").notifier_builder().create()
        self._command_listener = transport.event(self.node, namespace, "command_event").listener_builder().create()
        self._server = None
        if serve_plant_control:
            self._server = (
                transport.request_response(
                    self.node, namespace, "plant_control", wire.PlantRequest, wire.PlantResponse, plant=True
                )
                .server_builder()
                .create()
            )

    # -- commands -------------------------------------------------------

    def poll_commands(self, now_ns: int | None = None) -> "wire.JointVelocityCommand | None":
        """Receives every pending command; keeps the newest valid one (feeding
        the watchdog); refuses and counts invalid ones. Returns the newest
        valid command received by this call, or None."""
        now = transport.now_ns() if now_ns is None else now_ns
        newest = None
        while True:
            sample = self._command_sub.receive()
            if sample is None:
                break
            cmd = wire.JointVelocityCommand.from_buffer_copy(sample.payload().contents)
            sample.delete()
            why = validate_command(cmd, self.n)
            if why is not None:
                self.commands_refused += 1
                self.last_refusal = why
                continue
            newest = cmd
        if newest is not None:
            self._latest = newest
            self.watchdog.feed(now)
            self.applied_command_seq = newest.seq
            self.commands_applied += 1
        return newest

    @property
    def latest(self) -> "wire.JointVelocityCommand | None":
        """The newest valid command received so far (None before the first)."""
        return self._latest

    def command_dq(self, now_ns: int | None = None) -> np.ndarray:
        """The velocity to apply now: the newest valid command's dq, or zero
        when the watchdog expired or the plant is not in velocity control."""
        now = transport.now_ns() if now_ns is None else now_ns
        self.poll_commands(now)
        expired = self.watchdog.expired(now)
        if expired:
            self.flags |= int(wire.PlantFlag.WATCHDOG)
        else:
            self.flags &= ~int(wire.PlantFlag.WATCHDOG)
        if expired or self._latest is None or self.state != wire.PlantState.VELOCITY_CONTROL:
            # The contract: 0 = no command of servod's applied this cycle.
            self.applied_command_seq = 0
            return np.zeros(self.n)
        return np.array(self._latest.dq[: self.n], dtype=float)

    def wait_command_event(self, timeout_s: float) -> None:
        """Sleeps until servod announces a command (or `timeout_s`)."""
        self._command_listener.timed_wait(transport.iox2.Duration.from_secs_f64(timeout_s))

    # -- samples --------------------------------------------------------

    def joint_state(self, q, dq, stamp_ns: int, sim_time_ns: int = 0, limit_flags=None) -> "wire.JointState":
        """A `JointState` of this plant (seq is assigned by `publish`)."""
        js = wire.JointState()
        js.format_version = wire.FORMAT_VERSION
        js.robot = self.robot
        js.stamp_ns = stamp_ns
        js.sim_time_ns = sim_time_ns
        js.n_joints = self.n
        js.plant_state = int(self.state)
        js.plant_flags = self.flags
        js.applied_command_seq = self.applied_command_seq
        n = self.n
        # Slice assignment: one ctypes call per array, not one per joint.
        js.q[:n] = [float(v) for v in q[:n]]
        js.dq[:n] = [float(v) for v in dq[:n]]
        js.q_min[:n] = self._q_min_list
        js.q_max[:n] = self._q_max_list
        if limit_flags is not None:
            js.limit_flags[:n] = [int(v) for v in limit_flags[:n]]
        return js

    def publish(self, joint: "wire.JointState", sensor: "wire.SensorSample | None") -> int:
        """Publishes the samples of one instant under a new seq, then notifies
        `sample_event`. Returns the seq."""
        self.seq += 1
        joint.seq = self.seq
        self._joint_pub.send_copy(joint)
        self._last_joint = joint
        if sensor is not None:
            sensor.format_version = wire.FORMAT_VERSION
            sensor.seq = self.seq
            sensor.joint_seq = self.seq
            self._sensor_pub.send_copy(sensor)
        self._notifier.notify()
        return self.seq

    def republish(self, joint: "wire.JointState", sensor: "wire.SensorSample | None") -> None:
        """Sends the samples of the last `publish` again, same seq (a
        lockstep plant does so while it waits for their command), then
        notifies `sample_event`."""
        self._joint_pub.send_copy(joint)
        if sensor is not None:
            self._sensor_pub.send_copy(sensor)
        self._notifier.notify()

    # -- plant_control --------------------------------------------------

    def serve_requests(self, on_teleport=None, current_joint_state=None) -> int:
        """Answers pending `plant_control` requests: Status, Enable, Stop,
        EmergencyStop (held until Enable), Teleport (through `on_teleport(q)`
        when given). Each response carries `current_joint_state()` when
        given, else the last published joint state. Returns how many were
        answered."""
        if self._server is None:
            return 0
        n = 0
        while True:
            active = self._server.receive()
            if active is None:
                return n
            n += 1
            req = wire.PlantRequest.from_buffer_copy(active.payload().contents)
            resp = wire.PlantResponse()
            resp.format_version = wire.FORMAT_VERSION
            resp.id = req.id
            code, message = self._handle(req, on_teleport)
            resp.code = int(code)
            transport.set_text(resp.message, message)
            if current_joint_state is not None:
                resp.joint_state = current_joint_state()
            elif self._last_joint is not None:
                resp.joint_state = self._last_joint
            active.send_copy(resp)
            active.delete()

    def _handle(self, req, on_teleport):
        ok = wire.ResponseCode.OK
        if req.format_version != wire.FORMAT_VERSION:
            return wire.ResponseCode.MALFORMED, f"format version {req.format_version}, expected {wire.FORMAT_VERSION}"
        try:
            code = wire.PlantRequestCode(req.code)
        except ValueError:
            return wire.ResponseCode.MALFORMED, f"unknown plant request code {req.code}"
        if code == wire.PlantRequestCode.STATUS:
            return ok, "ok"
        if code == wire.PlantRequestCode.ENABLE:
            self.state = wire.PlantState.VELOCITY_CONTROL
            return ok, "velocity control"
        if code == wire.PlantRequestCode.STOP:
            if self.state != wire.PlantState.EMERGENCY_STOP:
                self.state = wire.PlantState.STOPPED
            return ok, "stopped"
        if code == wire.PlantRequestCode.EMERGENCY_STOP:
            self.state = wire.PlantState.EMERGENCY_STOP
            return ok, "emergency stop: no motion until enable"
        if code == wire.PlantRequestCode.TELEPORT and on_teleport is not None:
            q = list(req.q[: self.n])
            if not all(math.isfinite(v) for v in q):
                return wire.ResponseCode.NOT_FINITE, "teleport: q must be finite"
            on_teleport(np.array(q))
            return ok, "teleported"
        return wire.ResponseCode.REFUSED, f"{code.name.lower()} is not supported by this plant"
