"""For the Cyclone DDS interop suite only (tests/python/test_cyclone_interop.py): ROS 2 message classes built at run time from .msg text, serialisable by Cyclone DDS.

Why: without a ROS 2 install there is no rosidl generator, yet a DDS peer only sees the wire
format, which the .msg field list fixes completely. So we parse .msg syntax and build
`cyclonedds.idl.IdlStruct` dataclasses with the ROS 2 type name `<pkg>::msg::dds_::<Type>_`,
unkeyed, fields in .msg order -- the same bytes rmw_cyclonedds_cpp and ros2-client put on the wire.

Classes behave like rclpy's generated messages where it matters for tests: `Msg()` gives defaults,
`Msg(field=value)` sets fields, constants are class attributes, `get_fields_and_field_types()`.
Differences from rclpy: numeric arrays are plain lists (rclpy: numpy/array.array), and `byte`
fields and constants are ints (rclpy: 1-byte `bytes`); compare against the class constants
(`DiagnosticStatus.WARN`) and code runs unchanged on both.

Sources: the embedded standard definitions (`navros.stdmsgs`) and package `nav_correction_msgs`
from the repo's `msg/*.msg` (override the folder with env NAVROS_MSG_PATH; several folders may be
given separated by `:`; a folder `<dir>/<pkg>/msg/*.msg` is also recognised).
"""

from __future__ import annotations

import collections
import dataclasses
import os
import re
import time
from typing import Any, Dict, List, Optional, Tuple

from . import stdmsgs
from ..msgutil import (is_message, message_to_ordereddict, message_to_yaml, message_type_name,  # noqa: F401
                       set_message_fields)

OUR_PACKAGE = "nav_correction_msgs"

# .msg primitive -> (cyclonedds type name in cyclonedds.idl.types or builtin, default, IDL name)
PRIMITIVES = {
    "bool": ("bool", False, "boolean"),
    "byte": ("byte", 0, "octet"),
    "char": ("uint8", 0, "uint8"),
    "int8": ("int8", 0, "int8"),
    "uint8": ("uint8", 0, "uint8"),
    "int16": ("int16", 0, "int16"),
    "uint16": ("uint16", 0, "uint16"),
    "int32": ("int32", 0, "int32"),
    "uint32": ("uint32", 0, "uint32"),
    "int64": ("int64", 0, "int64"),
    "uint64": ("uint64", 0, "uint64"),
    "float32": ("float32", 0.0, "float"),
    "float64": ("float64", 0.0, "double"),
    "string": ("str", "", "string"),
    "wstring": ("wstr", "", "wstring"),
}
_INT_RANGES = {
    "int8": (-2**7, 2**7 - 1), "uint8": (0, 255), "byte": (0, 255), "char": (0, 255),
    "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}


class MsgParseError(ValueError):
    pass


@dataclasses.dataclass
class FieldType:
    """A parsed .msg type: base (primitive name or 'pkg/Type'), string bound, array shape."""
    base: str
    string_bound: Optional[int] = None
    is_array: bool = False
    array_size: Optional[int] = None  # fixed size T[N]
    array_bound: Optional[int] = None  # bounded T[<=N]

    @property
    def is_primitive(self) -> bool:
        return self.base in PRIMITIVES

    @property
    def is_fixed_array(self) -> bool:
        return self.is_array and self.array_size is not None

    def element_rosidl(self) -> str:
        if self.is_primitive:
            name = PRIMITIVES[self.base][2]
            if self.base in ("string", "wstring") and self.string_bound is not None:
                return f"{name}<{self.string_bound}>"
            return name
        return self.base

    def rosidl(self) -> str:
        """Type string as rclpy's get_fields_and_field_types() gives it."""
        el = self.element_rosidl()
        if not self.is_array:
            return el
        if self.array_size is not None:
            return f"{el}[{self.array_size}]"
        if self.array_bound is not None:
            return f"sequence<{el}, {self.array_bound}>"
        return f"sequence<{el}>"


@dataclasses.dataclass
class Field:
    name: str
    type: FieldType
    default: Any = None  # parsed default value, None if not given


@dataclasses.dataclass
class Constant:
    name: str
    type: FieldType
    value: Any


@dataclasses.dataclass
class MsgSpec:
    package: str
    name: str
    fields: List[Field]
    constants: List[Constant]


_TYPE_RE = re.compile(
    r"^(?P<base>[A-Za-z][A-Za-z0-9_]*(?:/[A-Za-z][A-Za-z0-9_]*)?)"
    r"(?:<=(?P<sbound>\d+))?"
    r"(?P<arr>\[(?P<abound><=)?(?P<asize>\d*)\])?$")
_CONST_RE = re.compile(r"^(?P<type>\S+)\s+(?P<name>[A-Za-z][A-Za-z0-9_]*)\s*=\s*(?P<value>.*)$")
_FIELD_RE = re.compile(r"^(?P<type>\S+)\s+(?P<name>[A-Za-z][A-Za-z0-9_]*)(?:\s+(?P<default>.*))?$")


def _strip_comment(line: str) -> str:
    """Remove a trailing '# comment', ignoring '#' inside quoted strings."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def parse_type(text: str, package: str) -> FieldType:
    m = _TYPE_RE.match(text)
    if not m:
        raise MsgParseError(f"bad type {text!r}")
    base = m.group("base")
    if base == "Header":
        base = "std_msgs/Header"
    elif base not in PRIMITIVES and "/" not in base:
        base = f"{package}/{base}"
    ft = FieldType(base=base)
    if m.group("sbound"):
        if base not in ("string", "wstring"):
            raise MsgParseError(f"only strings take <=N: {text!r}")
        ft.string_bound = int(m.group("sbound"))
    if m.group("arr"):
        ft.is_array = True
        size = m.group("asize")
        if m.group("abound"):
            if not size:
                raise MsgParseError(f"bounded array needs a bound: {text!r}")
            ft.array_bound = int(size)
        elif size:
            ft.array_size = int(size)
    return ft


def _parse_scalar(base: str, text: str) -> Any:
    text = text.strip()
    if base == "bool":
        low = text.lower()
        if low in ("true", "1"):
            return True
        if low in ("false", "0"):
            return False
        raise MsgParseError(f"bad bool {text!r}")
    if base in _INT_RANGES:
        v = int(text, 0)
        lo, hi = _INT_RANGES[base]
        if not lo <= v <= hi:
            raise MsgParseError(f"{v} out of range for {base}")
        return v
    if base in ("float32", "float64"):
        return float(text)
    if base in ("string", "wstring"):
        if len(text) >= 2 and text[0] == text[-1] and text[0] in "'\"":
            inner = text[1:-1]
            return inner.replace("\\" + text[0], text[0])
        return text
    raise MsgParseError(f"type {base} cannot have a value")


def _split_array_literal(text: str) -> List[str]:
    text = text.strip()
    if not (text.startswith("[") and text.endswith("]")):
        raise MsgParseError(f"array value must be [..]: {text!r}")
    inner = text[1:-1].strip()
    if not inner:
        return []
    items, cur, quote = [], "", None
    for ch in inner:
        if quote:
            cur += ch
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
            cur += ch
        elif ch == ",":
            items.append(cur)
            cur = ""
        else:
            cur += ch
    items.append(cur)
    return [s.strip() for s in items]


def parse_value(ft: FieldType, text: str) -> Any:
    if not ft.is_primitive:
        raise MsgParseError(f"non-primitive {ft.base} cannot have a default value")
    if ft.is_array:
        vals = [_parse_scalar(ft.base, s) for s in _split_array_literal(text)]
        if ft.array_size is not None and len(vals) != ft.array_size:
            raise MsgParseError(f"default needs {ft.array_size} values, got {len(vals)}")
        if ft.array_bound is not None and len(vals) > ft.array_bound:
            raise MsgParseError(f"default exceeds bound {ft.array_bound}")
        return vals
    v = _parse_scalar(ft.base, text)
    if ft.string_bound is not None and len(v) > ft.string_bound:
        raise MsgParseError(f"default exceeds string bound {ft.string_bound}")
    return v


def parse_msg(text: str, package: str, name: str) -> MsgSpec:
    """Parse .msg text into a MsgSpec (fields in order, constants)."""
    fields: List[Field] = []
    constants: List[Constant] = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        # String constants/defaults keep '#' only when quoted; everything else loses the comment.
        line = _strip_comment(line).strip()
        if not line:
            continue
        try:
            cm = _CONST_RE.match(line)
            if cm:
                ft = parse_type(cm.group("type"), package)
                if ft.is_array or not ft.is_primitive:
                    raise MsgParseError("constants must be primitive scalars")
                value_text = cm.group("value")
                if ft.base not in ("string", "wstring"):
                    value_text = value_text.strip()
                constants.append(Constant(cm.group("name"), ft, parse_value(ft, value_text)))
                continue
            fm = _FIELD_RE.match(line)
            if not fm:
                raise MsgParseError(f"cannot parse {line!r}")
            ft = parse_type(fm.group("type"), package)
            default = fm.group("default")
            fields.append(Field(fm.group("name"), ft,
                                parse_value(ft, default) if default is not None else None))
        except (MsgParseError, ValueError) as e:
            raise MsgParseError(f"{package}/{name}.msg:{lineno}: {e}") from None
    names = [f.name for f in fields]
    if len(set(names)) != len(names):
        raise MsgParseError(f"{package}/{name}: duplicate field names")
    return MsgSpec(package, name, fields, constants)


# ---------------------------------------------------------------------------------------------
# Class construction


def dds_type_name(ros_type: str) -> str:
    """'pkg/msg/Type' or 'pkg/Type' -> 'pkg::msg::dds_::Type_'."""
    pkg, name = _split_type(ros_type)
    return f"{pkg}::msg::dds_::{name}_"


def ros_type_from_dds(dds_name: str) -> Optional[str]:
    """'pkg::msg::dds_::Type_' -> 'pkg/msg/Type' (None if not a ROS 2 type name)."""
    m = re.match(r"^(\w+)::(msg|srv|action)::dds_::(\w+)_$", dds_name)
    if not m:
        return None
    return f"{m.group(1)}/{m.group(2)}/{m.group(3)}"


def _split_type(ros_type: str) -> Tuple[str, str]:
    parts = ros_type.strip().split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"bad message type {ros_type!r} (want pkg/msg/Type)")


def _default_msg_dirs() -> List[str]:
    env = os.environ.get("NAVROS_MSG_PATH")
    if env:
        return [d for d in env.split(os.pathsep) if d]
    here = os.path.dirname(os.path.abspath(__file__))
    return [os.path.normpath(os.path.join(here, "..", "..", "..", "msg"))]


class _Registry:
    def __init__(self):
        self._texts: Dict[str, str] = {}
        self._classes: Dict[str, type] = {}
        self._loaded_dirs: Optional[List[str]] = None

    def _load_dirs(self):
        dirs = _default_msg_dirs()
        if self._loaded_dirs == dirs:
            return
        self._loaded_dirs = dirs
        for d in dirs:
            if not os.path.isdir(d):
                continue
            for entry in sorted(os.listdir(d)):
                p = os.path.join(d, entry)
                if entry.endswith(".msg"):
                    with open(p, encoding="utf-8") as f:
                        self._texts.setdefault(f"{OUR_PACKAGE}/{entry[:-4]}", f.read())
                elif os.path.isdir(os.path.join(p, "msg")):
                    for m in sorted(os.listdir(os.path.join(p, "msg"))):
                        if m.endswith(".msg"):
                            with open(os.path.join(p, "msg", m), encoding="utf-8") as f:
                                self._texts.setdefault(f"{entry}/{m[:-4]}", f.read())

    def texts(self) -> Dict[str, str]:
        self._load_dirs()
        merged = dict(stdmsgs.DEFINITIONS)
        for k, v in self._texts.items():
            merged.setdefault(k, v)
        return merged

    def known_types(self) -> List[str]:
        return sorted(f"{k.split('/')[0]}/msg/{k.split('/')[1]}" for k in self.texts())

    def register(self, ros_type: str, text: str):
        pkg, name = _split_type(ros_type)
        self._texts[f"{pkg}/{name}"] = text
        self._classes.pop(f"{pkg}/{name}", None)

    def get(self, ros_type: str, _stack=()) -> type:
        pkg, name = _split_type(ros_type)
        key = f"{pkg}/{name}"
        if key in self._classes:
            return self._classes[key]
        if key in _stack:
            raise MsgParseError(f"recursive message definition: {' -> '.join(_stack + (key,))}")
        texts = self.texts()
        if key not in texts:
            raise LookupError(f"unknown message type {pkg}/msg/{name} "
                              f"(known: {', '.join(self.known_types())})")
        spec = parse_msg(texts[key], pkg, name)
        nested = {}
        for f in spec.fields:
            if not f.type.is_primitive:
                nested[f.type.base] = self.get(f.type.base, _stack + (key,))
        cls = _build_class(spec, nested)
        self._classes[key] = cls
        return cls


_REGISTRY = _Registry()


def _idl_element(ft: FieldType, nested: Dict[str, type]):
    from cyclonedds.idl import types as t
    if not ft.is_primitive:
        return nested[ft.base]
    tname = PRIMITIVES[ft.base][0]
    if tname == "bool":
        return bool
    if tname == "str":
        return t.bounded_str[ft.string_bound] if ft.string_bound is not None else str
    if tname == "wstr":
        raise NotImplementedError("wstring fields are not supported by the Cyclone backend")
    return getattr(t, tname)


def _idl_type(ft: FieldType, nested: Dict[str, type]):
    from cyclonedds.idl import types as t
    el = _idl_element(ft, nested)
    if not ft.is_array:
        return el
    if ft.array_size is not None:
        return t.array[el, ft.array_size]
    if ft.array_bound is not None:
        return t.sequence[el, ft.array_bound]
    return t.sequence[el]


def _default_factory(f: Field, nested: Dict[str, type]):
    ft = f.type
    if f.default is not None:
        d = f.default
        return (lambda: list(d)) if ft.is_array else (lambda: d)
    if ft.is_array:
        if ft.array_size is None:
            return list
        n = ft.array_size
        if ft.is_primitive:
            zero = PRIMITIVES[ft.base][1]
            return lambda: [zero] * n
        sub = nested[ft.base]
        return lambda: [sub() for _ in range(n)]
    if ft.is_primitive:
        zero = PRIMITIVES[ft.base][1]
        return lambda: zero
    return nested[ft.base]


def _rebuild(ros_type: str, values: dict):
    cls = get_message(ros_type)
    msg = cls()
    set_message_fields(msg, values)
    return msg


class _MsgMixin:
    """Methods shared by every generated message class."""

    @classmethod
    def get_fields_and_field_types(cls) -> Dict[str, str]:
        return {f.name: f.type.rosidl() for f in cls._navros_spec.fields}

    def __reduce__(self):
        return (_rebuild, (self._navros_type, dict(message_to_ordereddict(self))))

    def __repr__(self):
        inner = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in self._navros_spec.fields)
        return f"{self._navros_spec.package}.msg.{self._navros_spec.name}({inner})"


def _build_class(spec: MsgSpec, nested: Dict[str, type], typename: Optional[str] = None,
                 ros_type: Optional[str] = None) -> type:
    from cyclonedds.idl import IdlMeta, IdlStruct
    typename = typename or f"{spec.package}::msg::dds_::{spec.name}_"
    bases = (IdlStruct,)  # no mixin base: the XTypes builder treats every base as a struct
    ns = IdlMeta.__prepare__(spec.name, bases, typename=typename)
    for attr in ("get_fields_and_field_types", "__reduce__", "__repr__"):
        ns[attr] = _MsgMixin.__dict__[attr]
    if not spec.fields:
        # rosidl gives an empty message one uint8 member so the struct is valid IDL.
        spec = MsgSpec(spec.package, spec.name,
                       [Field("structure_needs_at_least_one_member", FieldType("uint8"))],
                       spec.constants)
    for f in spec.fields:
        ns["__annotations__"][f.name] = _idl_type(f.type, nested)
        ns[f.name] = dataclasses.field(default_factory=_default_factory(f, nested))
    ns["__module__"] = f"{spec.package}.msg"
    ns["__qualname__"] = spec.name
    cls = IdlMeta(spec.name, bases, ns, typename=typename)
    cls = dataclasses.dataclass(cls, repr=False)
    cls._navros_spec = spec
    cls._navros_type = ros_type or f"{spec.package}/msg/{spec.name}"
    cls._navros_dds_type = typename
    cls._navros_nested = dict(nested)
    for c in spec.constants:
        setattr(cls, c.name, c.value)
    return cls


# ---------------------------------------------------------------------------------------------
# rosidl_runtime_py-shaped helpers


def get_message(identifier: str) -> type:
    """Message class for 'pkg/msg/Type' (or 'pkg/Type'), like rosidl_runtime_py's get_message."""
    return _REGISTRY.get(identifier)


_SERVICES: Dict[Tuple[str, bool], Tuple[type, type]] = {}

# rmw_cyclonedds_cpp puts `struct cdds_request_header_t { uint64_t guid; int64_t seq; }` in front
# of every request and reply payload; both are 8-byte members, so a struct that starts with them
# has exactly those bytes.
_CYCLONE_HEADER = [Field("navros_request_guid", FieldType("uint64")), Field("navros_request_seq", FieldType("int64"))]


def get_service(identifier: str, cyclone_header: bool = True) -> Tuple[type, type]:
    """(Request, Response) classes of service 'pkg/srv/Name' with the DDS type names
    `pkg::srv::dds_::Name_Request_` / `_Response_`; with `cyclone_header`, each starts with
    rmw_cyclonedds_cpp's request header (`navros_request_guid`, `navros_request_seq`)."""
    parts = identifier.strip().split("/")
    if len(parts) == 3 and parts[1] == "srv":
        pkg, name = parts[0], parts[2]
    elif len(parts) == 2:
        pkg, name = parts
    else:
        raise ValueError(f"bad service type {identifier!r} (want pkg/srv/Name)")
    key = (f"{pkg}/{name}", cyclone_header)
    if key in _SERVICES:
        return _SERVICES[key]
    if f"{pkg}/{name}" not in stdmsgs.SERVICES:
        raise LookupError(f"unknown service type {pkg}/srv/{name} (known: {', '.join(sorted(stdmsgs.SERVICES))})")
    out = []
    for part, text in zip(("Request", "Response"), stdmsgs.SERVICES[f"{pkg}/{name}"]):
        spec = parse_msg(text, pkg, f"{name}_{part}")
        nested = {f.type.base: _REGISTRY.get(f.type.base) for f in spec.fields if not f.type.is_primitive}
        if cyclone_header:
            spec = MsgSpec(spec.package, spec.name, _CYCLONE_HEADER + spec.fields, spec.constants)
        out.append(_build_class(spec, nested, typename=f"{pkg}::srv::dds_::{name}_{part}_",
                                ros_type=f"{pkg}/srv/{name}_{part}"))
    _SERVICES[key] = (out[0], out[1])
    return _SERVICES[key]


def register_message(identifier: str, msg_text: str) -> None:
    """Add (or replace) a definition at run time, e.g. for tests of an extra package."""
    _REGISTRY.register(identifier, msg_text)


def known_message_types() -> List[str]:
    return _REGISTRY.known_types()


