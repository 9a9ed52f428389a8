"""A ROS 2 parameter client on real rclpy: the calls `ros2 param list/get/set/describe` make.

    import navros
    from navros.params import ParameterClient
    navros.init(); node = navros.create_node("probe")
    c = ParameterClient(node, "/nav_correction_node")
    c.wait_for_services(10.0)
    c.list()                       # -> ([names], [prefixes])
    c.get(["filter.estimator"])    # -> ["kalman"]   (None: not set)
    c.set({"filter.estimator": "jazwinski"})  # -> [(True, "")]
    c.describe(["qos_depth"])      # -> [{"name", "type", "description", "read_only", ...}]

These are rclpy's own service clients (what AsyncParameterClient and `ros2 param` use), so they
speak rmw_fastrtps_cpp's request/reply mapping. The interop suite's Cyclone peer has the same
calls in rmw_cyclonedds_cpp's mapping (navros.cyclone.params.CycloneParameterClient);
nav_correction_node serves both mappings at once.

`events(node)` subscribes to /parameter_events.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

from . import get_message, spin_until

SERVICES = {
    "list_parameters": "ListParameters",
    "get_parameters": "GetParameters",
    "get_parameter_types": "GetParameterTypes",
    "set_parameters": "SetParameters",
    "set_parameters_atomically": "SetParametersAtomically",
    "describe_parameters": "DescribeParameters",
}

# rcl_interfaces/msg/ParameterType
NOT_SET, BOOL, INTEGER, DOUBLE, STRING, BYTE_ARRAY, BOOL_ARRAY, INTEGER_ARRAY, DOUBLE_ARRAY, STRING_ARRAY = range(10)
TYPE_NAMES = {NOT_SET: "not set", BOOL: "boolean", INTEGER: "integer", DOUBLE: "double", STRING: "string",
              BYTE_ARRAY: "byte array", BOOL_ARRAY: "boolean array", INTEGER_ARRAY: "integer array",
              DOUBLE_ARRAY: "double array", STRING_ARRAY: "string array"}


class ParameterServiceError(RuntimeError):
    """A service did not answer (not running, another RMW's mapping, lost reply)."""


def type_of(value: Any) -> int:
    if value is None:
        return NOT_SET
    if isinstance(value, bool):
        return BOOL
    if isinstance(value, int):
        return INTEGER
    if isinstance(value, float):
        return DOUBLE
    if isinstance(value, str):
        return STRING
    if isinstance(value, (bytes, bytearray)):
        return BYTE_ARRAY
    if isinstance(value, (list, tuple)):
        if all(isinstance(x, bool) for x in value) and value:
            return BOOL_ARRAY
        if all(isinstance(x, int) and not isinstance(x, bool) for x in value) and value:
            return INTEGER_ARRAY
        if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
            return DOUBLE_ARRAY
        if all(isinstance(x, str) for x in value):
            return STRING_ARRAY
    raise TypeError(f"no ROS 2 parameter type holds {value!r}")


def value_of(pv) -> Any:
    """A rcl_interfaces/ParameterValue (rclpy's or the Cyclone peer's class) as a Python value."""
    t = pv.type
    return {NOT_SET: lambda: None, BOOL: lambda: bool(pv.bool_value), INTEGER: lambda: int(pv.integer_value),
            DOUBLE: lambda: float(pv.double_value), STRING: lambda: str(pv.string_value),
            BYTE_ARRAY: lambda: bytes(b[0] if isinstance(b, bytes) else b for b in pv.byte_array_value), BOOL_ARRAY: lambda: [bool(x) for x in pv.bool_array_value],
            INTEGER_ARRAY: lambda: [int(x) for x in pv.integer_array_value],
            DOUBLE_ARRAY: lambda: [float(x) for x in pv.double_array_value],
            STRING_ARRAY: lambda: [str(x) for x in pv.string_array_value]}.get(t, lambda: None)()


def parameter_value(value: Any, message=None):
    """A Python value as an rcl_interfaces/msg/ParameterValue: rclpy's, or (message=the Cyclone
    peer's get_message) navros.cyclone's."""
    PV = (message or get_message)("rcl_interfaces/msg/ParameterValue")
    t = type_of(value)
    pv = PV()
    pv.type = t
    if t == BOOL:
        pv.bool_value = value
    elif t == INTEGER:
        pv.integer_value = value
    elif t == DOUBLE:
        pv.double_value = value
    elif t == STRING:
        pv.string_value = value
    elif t == BYTE_ARRAY:
        pv.byte_array_value = [bytes([b]) for b in value] if message is None else list(value)
    elif t == BOOL_ARRAY:
        pv.bool_array_value = list(value)
    elif t == INTEGER_ARRAY:
        pv.integer_array_value = list(value)
    elif t == DOUBLE_ARRAY:
        pv.double_array_value = [float(x) for x in value]
    elif t == STRING_ARRAY:
        pv.string_array_value = list(value)
    return pv


def _parameters(values: Dict[str, Any], message=None) -> list:
    P = (message or get_message)("rcl_interfaces/msg/Parameter")
    return [P(name=k, value=parameter_value(v, message)) for k, v in values.items()]


def _descriptor(d) -> dict:
    return dict(name=d.name, type=int(d.type), type_name=TYPE_NAMES.get(int(d.type), str(d.type)),
                description=d.description, additional_constraints=d.additional_constraints,
                read_only=bool(d.read_only), dynamic_typing=bool(d.dynamic_typing))


def events(node, callback, depth: int = 1000):
    """Subscribe to /parameter_events (rcl_interfaces/msg/ParameterEvent)."""
    return node.create_subscription("rcl_interfaces/msg/ParameterEvent", "/parameter_events", callback, qos_depth=depth)


def event_summary(e) -> dict:
    """A ParameterEvent as {node, new: {name: value}, changed: {...}, deleted: [names]}."""
    return dict(node=e.node, new={p.name: value_of(p.value) for p in e.new_parameters},
                changed={p.name: value_of(p.value) for p in e.changed_parameters},
                deleted=[p.name for p in e.deleted_parameters])


class ParameterClient:
    """list/get/get_types/describe/set/set_atomically on one remote node; every call blocks (spinning
    `node`) up to `timeout_sec` and raises ParameterServiceError when no reply comes."""

    message = None      # the message lookup of the requests' classes (None: rclpy's)

    def __init__(self, node, target: str, timeout_sec: float = 5.0):
        self.node = node
        self.target = "/" + target.strip("/")
        self.timeout_sec = timeout_sec
        self._impl = self._make_impl(node, self.target)

    def _make_impl(self, node, target):
        return _RclpyImpl(node, target)

    def wait_for_services(self, timeout_sec: float = 10.0) -> bool:
        return self._impl.wait(timeout_sec)

    def close(self) -> None:
        """Delete this client's DDS endpoints (six request writers and six reply readers)."""
        self._impl.close()

    def _read(self, service: str, fields: dict):
        # A reply sent before the server matched our reply reader is lost (volatile, and the
        # RustDDS server cannot wait for the match as rmw's servers do): ask a read-only
        # question once more. A set is not repeated: it could apply twice.
        try:
            return self._impl.call(service, fields, self.timeout_sec / 2)
        except ParameterServiceError:
            return self._impl.call(service, fields, self.timeout_sec / 2)

    def list(self, prefixes: Sequence[str] = (), depth: int = 0) -> Tuple[List[str], List[str]]:
        r = self._read("list_parameters", dict(prefixes=list(prefixes), depth=int(depth)))
        return list(r.result.names), list(r.result.prefixes)

    def get(self, names: Sequence[str]) -> List[Any]:
        r = self._read("get_parameters", dict(names=list(names)))
        return [value_of(v) for v in r.values]

    def get_types(self, names: Sequence[str]) -> List[int]:
        r = self._read("get_parameter_types", dict(names=list(names)))
        return [int(t) for t in r.types]

    def describe(self, names: Sequence[str]) -> List[dict]:
        r = self._read("describe_parameters", dict(names=list(names)))
        return [_descriptor(d) for d in r.descriptors]

    def set(self, values: Dict[str, Any]) -> List[Tuple[bool, str]]:
        r = self._impl.call("set_parameters", dict(parameters=_parameters(values, self.message)), self.timeout_sec)
        return [(bool(x.successful), x.reason) for x in r.results]

    def set_atomically(self, values: Dict[str, Any]) -> Tuple[bool, str]:
        r = self._impl.call("set_parameters_atomically", dict(parameters=_parameters(values, self.message)), self.timeout_sec)
        return bool(r.result.successful), r.result.reason


class _RclpyImpl:
    """rclpy's own service clients (the ones AsyncParameterClient and `ros2 param` create)."""

    def __init__(self, node, target: str):
        import importlib
        self.node = node
        self.raw = node._node if hasattr(node, "_node") else node
        srv = importlib.import_module("rcl_interfaces.srv")
        self.types = {s: getattr(srv, t) for s, t in SERVICES.items()}
        self.clients = {s: self.raw.create_client(self.types[s], f"{target}/{s}") for s in SERVICES}

    def wait(self, timeout_sec: float) -> bool:
        return spin_until(self.node, lambda: all(c.service_is_ready() for c in self.clients.values()), timeout_sec)

    def close(self) -> None:
        for c in self.clients.values():
            self.raw.destroy_client(c)
        self.clients = {}

    def call(self, service: str, fields: dict, timeout_sec: float):
        req = self.types[service].Request()
        for k, v in fields.items():
            setattr(req, k, v)
        fut = self.clients[service].call_async(req)
        if not spin_until(self.node, fut.done, timeout_sec):
            self.clients[service].remove_pending_request(fut)
            raise ParameterServiceError(f"{service}: no reply within {timeout_sec} s")
        return fut.result()
