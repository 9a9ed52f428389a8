"""Message utilities the CLI and the tests use on real rclpy messages: a message as an ordered
dict, `set_message_fields` from a (YAML) mapping, and the text `ros2 topic echo` prints — what
rosidl_runtime_py does, which PyPI's Jazzy wheels lack. They need only `get_fields_and_field_types()`,
so they also work on the Cyclone interop peer's classes (navros.cyclone.msgs).
"""

from __future__ import annotations

import collections
import re
import time
from typing import Any, Dict


def is_message(obj: Any) -> bool:
    return hasattr(obj, "get_fields_and_field_types") and not isinstance(obj, type)


def message_type_name(msg_or_cls: Any) -> str:
    """'pkg/msg/Type' of a message instance or class (ours or rclpy's)."""
    cls = msg_or_cls if isinstance(msg_or_cls, type) else type(msg_or_cls)
    if hasattr(cls, "_navros_type"):
        return cls._navros_type
    mod = cls.__module__.split(".")  # rclpy: pkg.msg._type
    return f"{mod[0]}/msg/{cls.__name__}"


def _convert_value(v: Any) -> Any:
    if isinstance(v, bytes) and len(v) == 1:
        return v[0]     # an rclpy `byte` field (1-byte bytes) as its number: `level: 1`, not !!binary
    if is_message(v):
        return message_to_ordereddict(v)
    if isinstance(v, (list, tuple)) or type(v).__name__ in ("ndarray", "array"):
        return [_convert_value(x) for x in v]
    if type(v).__module__ == "numpy":
        return v.item()
    return v


def message_to_ordereddict(msg: Any) -> "collections.OrderedDict[str, Any]":
    """Fields in definition order, nested messages as OrderedDicts, arrays as lists."""
    out = collections.OrderedDict()
    for name in msg.get_fields_and_field_types():
        out[name] = _convert_value(getattr(msg, name))
    return out


def _field_types_of(msg: Any) -> Dict[str, str]:
    return msg.get_fields_and_field_types()


def _time_now_msg(msg_time_cls):
    ns = time.time_ns()
    t = msg_time_cls()
    t.sec = ns // 1_000_000_000
    t.nanosec = ns % 1_000_000_000
    return t


def _coerce_primitive(typ: str, v: Any, current: Any = None) -> Any:
    base = typ.split("<")[0]
    if base in ("octet", "char") or (base == "uint8" and isinstance(current, bytes)):
        want_bytes = isinstance(current, (bytes, bytearray))  # rclpy: byte fields are bytes
        if isinstance(v, (bytes, bytearray)):
            return bytes(v) if want_bytes else v[0]
        return bytes([int(v)]) if want_bytes else int(v)
    if base in ("double", "float"):
        if isinstance(v, bool):
            raise TypeError(f"expected a number, got {v!r}")
        return float(v)
    if base == "boolean":
        if isinstance(v, str):
            low = v.lower()
            if low in ("true", "false"):
                return low == "true"
        return bool(v)
    if base in ("string", "wstring"):
        return v if isinstance(v, str) else str(v)
    if isinstance(v, float):
        if not v.is_integer():
            raise TypeError(f"expected an integer for {typ}, got {v!r}")
        return int(v)
    return v if isinstance(v, (bytes, bytearray)) else int(v)


def set_message_fields(msg: Any, values: Dict[str, Any], expand_header_auto: bool = False,
                       expand_time_now: bool = False) -> None:
    """Set fields of msg from a (nested) dict, like rosidl_runtime_py.set_message_fields.

    With expand_time_now, a builtin_interfaces/Time field given as 'now' gets the current time;
    with expand_header_auto, a std_msgs/Header field given as 'auto' gets stamp=now.
    """
    types = _field_types_of(msg)
    if not isinstance(values, dict):
        raise TypeError(f"{message_type_name(msg)}: expected a mapping of fields, got {values!r}")
    for name, value in values.items():
        if name not in types:
            raise AttributeError(f"{message_type_name(msg)} has no field {name!r} "
                                 f"(fields: {', '.join(types)})")
        typ = types[name]
        current = getattr(msg, name)
        if is_message(current):
            cls = type(current)
            tname = message_type_name(cls)
            if isinstance(value, str) and value in ("now", "auto"):
                if tname == "builtin_interfaces/msg/Time" and (expand_time_now or value == "now"):
                    setattr(msg, name, _time_now_msg(cls))
                    continue
                if tname == "std_msgs/msg/Header" and (expand_header_auto or value == "auto"):
                    h = cls()
                    h.stamp = _time_now_msg(type(h.stamp))
                    setattr(msg, name, h)
                    continue
            if is_message(value):
                setattr(msg, name, value)
                continue
            sub = cls()
            set_message_fields(sub, value, expand_header_auto, expand_time_now)
            setattr(msg, name, sub)
            continue
        el_typ = re.sub(r"^sequence<(.*?)(, \d+)?>$", r"\1", typ)
        el_typ = re.sub(r"\[\d+\]$", "", el_typ)
        is_seq = el_typ != typ
        if is_seq:
            if not isinstance(value, (list, tuple)):
                raise TypeError(f"field {name!r} ({typ}) needs a list, got {value!r}")
            if "/" in el_typ:
                sub_cls = _nested_class(msg, name, el_typ)
                items = []
                for item in value:
                    if is_message(item):
                        items.append(item)
                    else:
                        m = sub_cls()
                        set_message_fields(m, item, expand_header_auto, expand_time_now)
                        items.append(m)
                value = items
            else:
                sample = current[0] if len(current) else None
                value = [_coerce_primitive(el_typ, x, sample) for x in value]
            m = re.search(r"\[(\d+)\]$", typ)
            if m and len(value) != int(m.group(1)):
                raise ValueError(f"field {name!r} needs exactly {m.group(1)} values")
            setattr(msg, name, value)
        else:
            setattr(msg, name, _coerce_primitive(typ, value, current))


def _nested_class(msg: Any, field: str, el_typ: str) -> type:
    cls = type(msg)
    if hasattr(cls, "_navros_spec"):
        for f in cls._navros_spec.fields:
            if f.name == field:
                return cls._navros_nested[f.type.base]
    # rclpy message: element type 'pkg/Type'
    pkg, name = el_typ.split("/")
    import importlib
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


# ---------------------------------------------------------------------------------------------
# Text form of `ros2 topic echo`


def _yaml_dumper():
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    def _repr_od(dumper, data):
        return dumper.represent_mapping("tag:yaml.org,2002:map", data.items())

    _Dumper.add_representer(collections.OrderedDict, _repr_od)
    return _Dumper


def message_to_yaml(msg: Any) -> str:
    """The text `ros2 topic echo` prints for one message (without the '---' line).

    ros2cli does yaml.dump(message_to_ordereddict(msg), allow_unicode=True, width=sys.maxsize);
    we do the same when PyYAML is installed, else a small emitter with the same shape.
    """
    od = message_to_ordereddict(msg)
    try:
        import yaml
    except ImportError:
        return "".join(_emit(od, 0))
    import sys
    return yaml.dump(od, Dumper=_yaml_dumper(), allow_unicode=True, width=sys.maxsize,
                     default_flow_style=False, sort_keys=False)


def _scalar_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if v != v:
            return ".nan"
        if v in (float("inf"), float("-inf")):
            return ".inf" if v > 0 else "-.inf"
        return repr(v)
    if isinstance(v, str):
        return v if v else "''"
    return str(v)


def _emit(obj: Any, indent: int):
    pad = " " * indent
    for k, v in obj.items():
        if isinstance(v, dict):
            yield f"{pad}{k}:\n" if v else f"{pad}{k}: {{}}\n"
            yield from _emit(v, indent + 2)
        elif isinstance(v, list):
            if not v:
                yield f"{pad}{k}: []\n"
                continue
            yield f"{pad}{k}:\n"
            for item in v:
                if isinstance(item, dict):
                    lines = list(_emit(item, indent + 2))
                    if lines:
                        lines[0] = pad + "- " + lines[0][indent + 2:]
                    yield from lines
                else:
                    yield f"{pad}- {_scalar_text(item)}\n"
        else:
            yield f"{pad}{k}: {_scalar_text(v)}\n"
