"""The client side: script an experiment against a running servod.

    c = Client("servod")
    c.status()                      # dict: scheme, fault names, ticks, error_px…
    c.switch("classic"); c.set("classic.lambda", 1.0)
    for t in c.watch(count=100):    # dicts with numpy arrays (dq, q, points_px…)
        print(t["error_px"])

Every call raises `Refused` with servod's own message when it answers with
an error code, and `NotRunning` when no servod serves the namespace.
"""

import itertools
import math
import os
import time

import numpy as np

from . import transport, wire

RESPONSE_TIMEOUT_S = 2.0
_ids = itertools.count(1)


class NotRunning(RuntimeError):
    """No servod answers on this namespace."""


class Refused(RuntimeError):
    """servod answered with an error code."""

    def __init__(self, code, message: str):
        super().__init__(f"{code.name.lower() if hasattr(code, 'name') else code}: {message}")
        self.code = code
        self.message = message


def fault_names(bits: int) -> list[str]:
    """The names of the set fault bits (empty when healthy)."""
    return [f.name.lower().replace("_", "-") for f in wire.Fault if bits & int(f)]


def _status_dict(s: "wire.StatusSnapshot") -> dict:
    return {
        "scheme": transport.text(s.scheme),
        "fault": fault_names(s.fault),
        "fault_bits": int(s.fault),
        "lockstep": bool(s.lockstep),
        "ticks": int(s.ticks),
        "missed_deadlines": int(s.missed_deadlines),
        "worst_compute_ns": int(s.worst_compute_ns),
        "rejected_samples": int(s.rejected_samples),
        "fault_ticks": int(s.fault_ticks),
        "lambda": float(getattr(s, "lambda")),
        "error_norm": float(s.error_norm),
        "error_px": float(s.error_px),
        "period_ns": int(s.period_ns),
        "uptime_ns": int(s.uptime_ns),
        "pid": int(s.pid),
        "target": np.array(s.target[:], dtype=float),
    }


def telemetry_dict(t: "wire.Telemetry") -> dict:
    """One telemetry record as a dict of numbers and numpy arrays."""
    n_pts = min(int(t.n_points), wire.MAX_POINTS)
    n_w = min(int(t.n_weights), wire.MAX_WEIGHTS)
    return {
        "seq": int(t.seq),
        "stamp_ns": int(t.stamp_ns),
        "tick": int(t.tick),
        "scheme": transport.text(t.scheme),
        "fault": fault_names(t.fault),
        "error_norm": float(t.error_norm),
        "error_px": float(t.error_px),
        "lambda": float(getattr(t, "lambda")),
        "dq": np.array(t.dq[:], dtype=float),
        "q": np.array(t.q[:], dtype=float),
        "weights": np.array(t.weights[:n_w], dtype=float),
        "points_px": np.array([t.points_px[i][:] for i in range(n_pts)], dtype=float).reshape(n_pts, 2),
        "desired_px": np.array([t.desired_px[i][:] for i in range(n_pts)], dtype=float).reshape(n_pts, 2),
        "compute_ns": int(t.compute_ns),
        "wake_jitter_ns": int(t.wake_jitter_ns),
    }


class Client:
    """A `control` client and a `telemetry` subscriber on `namespace`."""

    def __init__(self, namespace: str = "servod", node_name: str | None = None):
        self.namespace = namespace
        self.node = transport.node(node_name or f"py-client-{os.getpid()}")
        service = transport.request_response(
            self.node, namespace, "control", wire.ControlRequest, wire.ControlResponse, plant=False
        )
        self._client = service.client_builder().create()
        self._telemetry = None

    def call(self, req: "wire.ControlRequest", timeout_s: float = RESPONSE_TIMEOUT_S) -> "wire.ControlResponse":
        """Sends one request; returns the response whatever its code."""
        req.format_version = wire.FORMAT_VERSION
        req.id = next(_ids) + (os.getpid() << 32)
        pending = self._client.send_copy(req)
        if pending.number_of_server_connections == 0:
            raise NotRunning(f"no servod on namespace {self.namespace}")
        deadline = time.monotonic() + timeout_s
        while True:
            response = pending.receive()
            if response is not None:
                r = wire.ControlResponse.from_buffer_copy(response.payload().contents)
                response.delete()
                if r.id == req.id:
                    return r
                continue
            if time.monotonic() > deadline:
                raise TimeoutError(f"servod on namespace {self.namespace} did not answer within {timeout_s} s")
            time.sleep(0.001)

    def request(self, code: "wire.RequestCode", **fields) -> "wire.ControlResponse":
        """Sends a request and raises `Refused` unless servod answers Ok."""
        req = wire.ControlRequest()
        req.code = int(code)
        for k, v in fields.items():
            if k in ("name", "choice", "token"):
                transport.set_text(getattr(req, k), v)
            elif k == "values":
                for i, x in enumerate(v):
                    req.values[i] = float(x)
            else:
                setattr(req, k, v)
        r = self.call(req)
        try:
            code = wire.ResponseCode(r.code)
        except ValueError:
            raise Refused(r.code, f"unknown response code {r.code}") from None
        if code != wire.ResponseCode.OK:
            raise Refused(code, transport.text(r.message))
        return r

    def status(self) -> dict:
        """The daemon's snapshot as a dict."""
        return _status_dict(self.request(wire.RequestCode.STATUS).status)

    def switch(self, scheme: str) -> int:
        """Switches scheme (bumpless); returns the tick it took effect."""
        return int(self.request(wire.RequestCode.SWITCH, name=scheme).applied_tick)

    def set_gain(self, lambda_per_s: float) -> int:
        return int(self.request(wire.RequestCode.SET_GAIN, value=float(lambda_per_s)).applied_tick)

    def set(self, name: str, value) -> int:
        """Sets "scheme.param" to a number, or to a choice given by its name."""
        if isinstance(value, str):
            return int(self.request(wire.RequestCode.SET_PARAM, name=name, choice=value).applied_tick)
        if not math.isfinite(float(value)):
            raise ValueError(f"{name}: the value must be finite")
        return int(self.request(wire.RequestCode.SET_PARAM, name=name, value=float(value)).applied_tick)

    def set_target(self, t_m, thetau_rad=(0.0, 0.0, 0.0)) -> int:
        """Desired pose c*Mo: translation (m) and θu (rad)."""
        values = [*map(float, t_m), *map(float, thetau_rad)]
        return int(self.request(wire.RequestCode.SET_TARGET, values=values).applied_tick)

    def params(self, scheme: str = "") -> list[dict]:
        """Every parameter of `scheme` (empty: the current one)."""
        out, index, count = [], 0, 1
        while index < count:
            p = self.request(wire.RequestCode.GET_PARAM, name=scheme, index=index).param
            count = int(p.count)
            if count == 0:
                break
            out.append(
                {
                    "name": transport.text(p.name),
                    "unit": transport.text(p.unit),
                    "help": transport.text(p.help),
                    "value": p.value,
                    "default": p.default_value,
                    "min": p.min,
                    "max": p.max,
                }
            )
            index += 1
        return out

    def watch(self, count: int | None = None, duration_s: float | None = None, poll_s: float = 0.001):
        """Yields telemetry records as dicts until `count` records or `duration_s`."""
        if self._telemetry is None:
            self._telemetry = (
                transport.stream(self.node, self.namespace, "telemetry", wire.Telemetry, wire.QOS["telemetry_buffer"])
                .subscriber_builder()
                .create()
            )
        end = None if duration_s is None else time.monotonic() + duration_s
        seen = 0
        while (count is None or seen < count) and (end is None or time.monotonic() < end):
            sample = self._telemetry.receive()
            if sample is None:
                time.sleep(poll_s)
                continue
            t = wire.Telemetry.from_buffer_copy(sample.payload().contents)
            sample.delete()
            seen += 1
            yield telemetry_dict(t)
