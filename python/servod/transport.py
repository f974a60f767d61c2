"""iceoryx2 plumbing shared by the driver and the client side.

Every service is opened with `open_or_create` and exactly the settings the
Rust processes request (`wire.QOS`, from `shm_types::services::qos`): the
first process to open a service fixes its settings, and a peer asking for
more is refused, so a Python plant may start before or after servod.
"""

import time

import iceoryx2 as iox2

from . import wire

#: iceoryx2 event services keep their defaults in every Rust process.
EVENT_MAX_NOTIFIERS = 16
EVENT_MAX_LISTENERS = 16
#: Request-response settings of `plant_control` (viper-sim's `io::qos`).
RR_MAX_ACTIVE_REQUESTS_PER_CLIENT = 4
RR_MAX_RESPONSE_BUFFER_SIZE = 2


def now_ns() -> int:
    """CLOCK_MONOTONIC in ns, the clock of every `stamp_ns` on the wire."""
    return time.monotonic_ns()


def service_name(namespace: str, topic: str) -> "iox2.ServiceName":
    """`<namespace>/<topic>`, refusing namespaces servod would refuse."""
    ok = 0 < len(namespace) <= 64 and all(c.isalnum() or c in "_-" for c in namespace)
    if not ok or not namespace.isascii():
        raise ValueError(f"invalid namespace {namespace!r}: use 1 to 64 characters from [A-Za-z0-9_-]")
    return iox2.ServiceName.new(f"{namespace}/{topic}")


def quiet_logs() -> None:
    """iceoryx2 warns about a missing config file unless told otherwise."""
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)


def node(name: str) -> "iox2.Node":
    """An ipc node; signals are left to Python (Ctrl-C raises KeyboardInterrupt)."""
    quiet_logs()
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(name))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )


def stream(node, namespace: str, topic: str, payload, buffer: int):
    """Opens (or creates) a publish-subscribe service of `payload`."""
    q = wire.QOS
    return (
        node.service_builder(service_name(namespace, topic))
        .publish_subscribe(payload)
        .history_size(q["history"])
        .subscriber_max_buffer_size(buffer)
        .max_publishers(q["max_publishers"])
        .max_subscribers(q["max_subscribers"])
        .max_nodes(q["max_nodes"])
        .open_or_create()
    )


def event(node, namespace: str, topic: str):
    """Opens (or creates) an event service."""
    return (
        node.service_builder(service_name(namespace, topic))
        .event()
        .max_notifiers(EVENT_MAX_NOTIFIERS)
        .max_listeners(EVENT_MAX_LISTENERS)
        .max_nodes(wire.QOS["max_nodes"])
        .open_or_create()
    )


def request_response(node, namespace: str, topic: str, request, response, plant: bool):
    """Opens (or creates) a request-response service (`control` or `plant_control`)."""
    q = wire.QOS
    b = (
        node.service_builder(service_name(namespace, topic))
        .request_response(request, response)
        .max_clients(q["max_clients"])
        .max_servers(q["max_servers"])
        .max_nodes(q["max_nodes"])
    )
    if plant:
        b = b.max_active_requests_per_client(RR_MAX_ACTIVE_REQUESTS_PER_CLIENT).max_response_buffer_size(
            RR_MAX_RESPONSE_BUFFER_SIZE
        )
    return b.open_or_create()


def text(t) -> str:
    """A `FixedText_N` as str ("" when its length or encoding is invalid)."""
    n = int(t.len)
    if n > len(t.bytes):
        return ""
    try:
        return bytes(t.bytes[:n]).decode("utf-8")
    except UnicodeDecodeError:
        return ""


def set_text(t, s: str) -> None:
    """Writes `s` into a `FixedText_N`, truncated at a character boundary."""
    data = s.encode("utf-8")[: len(t.bytes)]
    while data:
        try:
            data.decode("utf-8")
            break
        except UnicodeDecodeError:
            data = data[:-1]
    for i in range(len(t.bytes)):
        t.bytes[i] = data[i] if i < len(data) else 0
    t.len = len(data)
