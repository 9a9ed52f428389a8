"""rosbag2 bags with implementations this project did not write (issue 22, item 3).

- `typestore()`: rosbags' ROS 2 Jazzy typestore with our `msg/*.msg` (nav_correction_msgs)
  registered from the .msg text via `rosbags.typesys.get_types_from_msg`;
- time: a float time → builtin_interfaces/Time by exact rounding to the nearest nanosecond
  (exact integer arithmetic on the double's ratio), and a Time → the float the Rust reader
  computes (`Time::as_secs_f64`: `sec as f64 + nanosec as f64 * 1e-9`, the same two IEEE operations);
- `decode_rosbags` / `decode_mcap`: every message of a bag, decoded by rosbags (our typestore) and
  by Foxglove's mcap + mcap-ros2-support (the schemas embedded in the bag), as plain Python
  values (`plain`), so the two can be compared with each other and with the expectations;
- `assert_same_sequence` / `first_difference`: exact equality of plain values, floats bit for bit
  (NaN equal to NaN), a failure naming the first differing message index and field;
- `serde_f64` / `json_text`: navc's JSON number parser (serde_json without `float_roundtrip`) and
  a text it parses to a given double, for the JSONL twin; `LogToBag`: a log record as the rosbags
  messages of a foreign recorder and the twin record.
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import struct
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
MSG_DIR = ROOT / "msg"
PKG = "nav_correction_msgs"


@functools.lru_cache(maxsize=1)
def typestore():
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    ts = get_typestore(Stores.ROS2_JAZZY)
    add = {}
    for f in sorted(MSG_DIR.glob("*.msg")):
        add.update(get_types_from_msg(f.read_text(), f"{PKG}/msg/{f.stem}"))
    ts.register(add)
    return ts


def ns_of(t_s: float) -> int:
    """The nanosecond nearest to the exact value of the double `t_s` (ties to even; integer arithmetic)."""
    num, den = float(t_s).as_integer_ratio()
    q, r = divmod(num * 10**9, den)
    if 2 * r > den or (2 * r == den and q % 2):
        q += 1
    return q


def time_of_ns(ns: int):
    T = typestore().types["builtin_interfaces/msg/Time"]
    return T(sec=ns // 10**9, nanosec=ns % 10**9)


def secs(sec: int, nanosec: int) -> float:
    """`Time::as_secs_f64` (src/wire/msg.rs): float(sec) + float(nanosec) * 1e-9."""
    return float(sec) + float(nanosec) * 1e-9


def stamp_ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


# ---------------------------------------------------------------- plain values and comparison

_SCALARS = (bool, int, float, str)


def plain(v):
    """A decoded message (rosbags dataclass or mcap_ros2 dynamic object) as dicts, lists, scalars."""
    t = type(v)
    if t in _SCALARS or v is None:
        return v
    if t is np.ndarray:
        return v.tolist()  # float64 → float, uint8 → int, bool_ → bool
    if t is list or t is tuple:
        if v and type(v[0]) in _SCALARS and all(type(x) is type(v[0]) for x in v):
            return list(v)
        return [plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (bytes, bytearray)):
        return list(v)
    if dataclasses.is_dataclass(v):  # rosbags: the message's fields in .msg order (not its constants)
        return {n: plain(getattr(v, n)) for n in _field_names(v.__msgtype__)}
    if hasattr(v, "__slots__") and v.__slots__:  # mcap_ros2: SimpleNamespace with the fields as slots
        return {k: plain(getattr(v, k)) for k in v.__slots__}
    raise TypeError(f"cannot make {type(v)} plain")


@functools.lru_cache(maxsize=None)
def _field_names(msgtype: str) -> tuple[str, ...]:
    return tuple(name for name, _ in typestore().fielddefs[msgtype][1])


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def first_difference(a, b, path="") -> str | None:
    """Where `a` and `b` first differ (floats bit for bit, any NaN equal to any NaN), or None."""
    if isinstance(a, bool) or isinstance(b, bool):
        return None if (type(a) is type(b) and a == b) else f"{path}: {a!r} != {b!r}"
    if isinstance(a, float) or isinstance(b, float):
        if not (isinstance(a, (float, int)) and isinstance(b, (float, int))):
            return f"{path}: {a!r} != {b!r}"
        a, b = float(a), float(b)
        if math.isnan(a) and math.isnan(b):
            return None
        return None if _bits(a) == _bits(b) else f"{path}: {a!r} != {b!r}"
    if isinstance(a, dict) and isinstance(b, dict):
        if list(a) != list(b):
            return f"{path}: fields {list(a)} != {list(b)}"
        for k in a:
            d = first_difference(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if (type(a) is type(b) and a == b) else f"{path}: {a!r} != {b!r}"


def assert_same_sequence(got: list, want: list, what: str):
    """Same count and every element equal; the failure names the first differing index and field."""
    assert len(got) == len(want), f"{what}: {len(got)} messages, expected {len(want)}"
    # repr is exact for these values (floats: shortest round-trip, so equal text = equal bits, -0.0
    # is not 0.0, every NaN is `nan`; 1 is not 1.0, True is not 1): a fast and strict first pass
    if repr(got) == repr(want):
        return
    for i, (g, w) in enumerate(zip(got, want)):
        d = first_difference(g, w)
        assert d is None, f"{what}: message {i} differs at {d}"
    raise AssertionError(f"{what}: reprs differ but no field does (a comparison bug)")


# ---------------------------------------------------------------- decoding a bag two ways

def mcap_file(bag: Path) -> Path:
    files = sorted(Path(bag).glob("*.mcap"))
    assert len(files) == 1, f"{bag}: expected one .mcap file, found {files}"
    return files[0]


def decode_rosbags(bag: Path) -> dict[str, list[tuple[int, dict]]]:
    """topic → [(log_time_ns, plain message)] in file order, by rosbags with our typestore."""
    from rosbags.rosbag2 import Reader

    ts = typestore()
    out: dict[str, list] = {}
    with Reader(bag) as r:
        for conn, t_ns, raw in r.messages():
            out.setdefault(conn.topic, []).append((t_ns, plain(ts.deserialize_cdr(raw, conn.msgtype))))
    return out


def decode_mcap(bag: Path) -> dict[str, list[tuple[int, dict]]]:
    """topic → [(log_time_ns, plain message)] in file order, by mcap + mcap_ros2 (embedded schemas)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(mcap_file(bag), "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in r.iter_decoded_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, plain(decoded)))
    return out


# ---------------------------------------------------------------- navc's JSON number parser
#
# navc reads JSON Lines with serde_json's `float_roundtrip` feature: a number is read to the
# correctly rounded double, as Python's float() reads it (before, without the feature, about one
# float in ten of a simulator log was read 1 ulp off; docs/bag_interop.md). `serde_f64` is that
# parser, `json_text` the text that reads back to a double (None: not a finite number).


def serde_f64(text: str) -> float:
    """What navc's serde_json (float_roundtrip) parses the JSON number `text` to."""
    return float(text)


def json_text(w: float) -> str | None:
    """A JSON number that navc parses to exactly `w` (shortest round trip), or None."""
    if not math.isfinite(w):
        return None  # navc's logs hold no NaN or infinity (serde_json writes them as null)
    return repr(w)


class Num(str):
    """A JSON number kept as its text (json.loads(parse_float=Num)): the twin writes it back as is."""


class Derived(float):
    """A double the twin must carry exactly (written with `json_text`)."""


def load_record(line: str) -> dict:
    return json.loads(line, parse_float=Num)


def dump_record(o) -> str:
    """A twin record as one JSON line: Num as its text, Derived by `json_text`."""
    if isinstance(o, Num):
        return o
    if isinstance(o, Derived):
        t = json_text(float(o))
        assert t is not None, f"no JSON text reaches {float(o)!r}"
        return t
    if isinstance(o, float):
        raise TypeError(f"a bare float {o!r} in a twin record (Num or Derived expected)")
    if isinstance(o, dict):
        return "{" + ",".join(f'"{k}":{dump_record(v)}' for k, v in o.items()) + "}"
    if isinstance(o, list):
        if all(type(v) is Num for v in o):
            return "[" + ",".join(o) + "]"
        return "[" + ",".join(dump_record(v) for v in o) + "]"
    return json.dumps(o, ensure_ascii=False)


def nav_value(n) -> float:
    """The double `navc replay --log` reads from a log number: what the foreign bag carries."""
    return serde_f64(n) if isinstance(n, Num) else float(n)


# ---------------------------------------------------------------- simulator log → messages (rosbags)

class LogToBag:
    """A simulator log record (`load_record`) as the rosbags message a foreign recorder would
    write, and the record the Rust reader will make of it (the JSONL twin). Frames as the
    simulator's. Every double of the bag is the one navc reads from the log's text (`nav_value`),
    so the twin keeps that text; the stamps are the record's time rounded to the nearest
    nanosecond (exactly, `ns_of`), and the twin's stamp is `secs(sec, nanosec)`.

    When no JSON text reaches a derived double (a stamp's `secs`, a fix's `radians(degrees)`), the
    bag's value is moved to the nearest one that has a text (the stamp by 1 ns steps, the degrees
    by 1 ulp steps) and counted in `moved`."""

    def __init__(self, frame_id="map", child_frame_id="base_link"):
        ts = typestore()
        self.T = {n: ts.types[n] for n in (
            "std_msgs/msg/Header", "geometry_msgs/msg/Vector3", "geometry_msgs/msg/Twist",
            "geometry_msgs/msg/TwistWithCovariance", "geometry_msgs/msg/TwistWithCovarianceStamped",
            "sensor_msgs/msg/NavSatFix", "sensor_msgs/msg/NavSatStatus", "rosgraph_msgs/msg/Clock",
            f"{PKG}/msg/InsSolution", f"{PKG}/msg/DopplerVelocity", f"{PKG}/msg/PrecessionAngles",
            f"{PKG}/msg/SimTruth")}
        self.frame_id, self.child = frame_id, child_frame_id
        self.moved = {"stamp": [], "fix_degrees": [], "diss_variance": []}

    def _hdr(self, t, frame):
        ns = ns_of(float(t))
        for d in (0, 1, -1, 2, -2, 3, -3):
            w = secs((ns + d) // 10**9, (ns + d) % 10**9)
            if json_text(w) is not None:
                break
        else:
            raise AssertionError(f"no stamp within 3 ns of {t} has a JSON text")
        if d:
            self.moved["stamp"].append((str(t), d))
        stamp = time_of_ns(ns + d)
        return self.T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame), Derived(secs(stamp.sec, stamp.nanosec))

    def _v3(self, v):
        return self.T["geometry_msgs/msg/Vector3"](x=nav_value(v[0]), y=nav_value(v[1]), z=nav_value(v[2]))

    def _moved_until_text(self, x0: float, f, what: str, n):
        """x0, or the nearest double (1-ulp steps, up to 8) for which f(x) has a JSON text."""
        cands, up, down = [x0], x0, x0
        for _ in range(8):
            up, down = math.nextafter(up, math.inf), math.nextafter(down, -math.inf)
            cands += [up, down]
        for x in cands:
            if json_text(f(x)) is not None:
                if x != x0:
                    self.moved[what].append(str(n))
                return x, Derived(f(x))
        raise AssertionError(f"{what}: no double within 8 ulp of {x0!r} ({n}) has a JSON text for the twin")

    def _degrees(self, n):
        """Degrees whose radians (the reader's `to_radians`) has a JSON text."""
        return self._moved_until_text(math.degrees(nav_value(n)), math.radians, "fix_degrees", n)

    def convert(self, rec: dict):
        """[(topic, message, log_time_ns, twin record or None)] for `rec`."""
        k = rec["kind"]
        T = self.T
        v = nav_value
        twin = dict(rec)
        if k == "ins":
            h, t = self._hdr(rec["t_s"], self.frame_id)
            m = T[f"{PKG}/msg/InsSolution"](
                header=h, latitude=v(rec["lat_rad"]), longitude=v(rec["lon_rad"]), altitude=v(rec["alt_m"]),
                velocity=self._v3(rec["vel_enu_mps"]), specific_force=self._v3(rec["specific_force_enu_mps2"]),
                roll=v(rec["roll_rad"]), pitch=v(rec["pitch_rad"]), yaw=v(rec["yaw_rad"]),
                platform_rate=self._v3(rec["platform_rate_rps"]))
            twin["t_s"] = t
            return [("/ins/solution", m, ns_of(float(rec["t_s"])), twin)]
        if k == "precession":
            h, t = self._hdr(rec["t_s"], self.child)
            a = [v(x) for x in rec["angles_rad"]]
            m = T[f"{PKG}/msg/PrecessionAngles"](header=h, delta=a[0], lambda_angle=a[1], theta=a[2])
            twin["t_s"] = t
            return [("/gyro/precession_angles", m, ns_of(float(rec["t_s"])), twin)]
        if k == "diss":
            h, t = self._hdr(rec["stamp_s"], self.child)
            sv, sd = v(rec["speed_std_mps"]), v(rec["drift_angle_std_rad"])
            vs, speed_sd = self._moved_until_text(sv * sv, math.sqrt, "diss_variance", rec["speed_std_mps"])
            vd, drift_sd = self._moved_until_text(sd * sd, math.sqrt, "diss_variance", rec["drift_angle_std_rad"])
            # the reader: sd = sqrt(variance) (IEEE sqrt, correctly rounded in both languages)
            m = T[f"{PKG}/msg/DopplerVelocity"](
                header=h, ground_speed=v(rec["ground_speed_mps"]), drift_angle=v(rec["drift_angle_rad"]),
                ground_speed_variance=vs, drift_angle_variance=vd)
            twin.update(stamp_s=t, speed_std_mps=speed_sd, drift_angle_std_rad=drift_sd)
            return [("/doppler/velocity", m, ns_of(float(rec["stamp_s"])), twin)]
        if k == "gnss_velocity":
            h, t = self._hdr(rec["stamp_s"], self.frame_id)
            c = [v(x) for x in rec["covariance_m2ps2"]]
            cov = np.zeros(36)
            for r in range(3):
                cov[r * 6:r * 6 + 3] = c[r * 3:r * 3 + 3]
                cov[(r + 3) * 7] = 1e6  # angular rates: unknown
            m = T["geometry_msgs/msg/TwistWithCovarianceStamped"](
                header=h, twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=self._v3(rec["vel_enu_mps"]), angular=self._v3([0.0] * 3)),
                    covariance=cov))
            twin["stamp_s"] = t  # available_s: kept (the twin's order is its line order)
            return [("/gnss/velocity", m, ns_of(float(rec["available_s"])), twin)]
        if k == "gnss_fix":
            h, t = self._hdr(rec["stamp_s"], self.frame_id)
            (lat_deg, lat), (lon_deg, lon) = self._degrees(rec["lat_rad"]), self._degrees(rec["lon_rad"])
            m = T["sensor_msgs/msg/NavSatFix"](
                header=h, status=T["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
                latitude=lat_deg, longitude=lon_deg, altitude=v(rec["alt_m"]),
                position_covariance=np.array([v(x) for x in rec["position_covariance_m2"]], dtype=np.float64),
                position_covariance_type=rec["position_covariance_type"])
            # the reader: f64::to_radians = x * (PI / 180) = math.radians (bit-identical; docs/bag_interop.md)
            twin.update(stamp_s=t, lat_rad=lat, lon_rad=lon)
            return [("/gnss/fix", m, ns_of(float(rec["stamp_s"])), twin)]
        if k == "truth":
            nav, err = rec["nav"], rec["errors"]
            h, t = self._hdr(nav["t_s"], self.frame_id)
            m = T[f"{PKG}/msg/SimTruth"](
                header=h, latitude=v(nav["lat_rad"]), longitude=v(nav["lon_rad"]), altitude=v(nav["alt_m"]),
                velocity=self._v3(nav["vel_enu_mps"]), roll=v(nav["roll_rad"]), pitch=v(nav["pitch_rad"]),
                yaw=v(nav["yaw_rad"]), load_factor=v(nav["load_factor"]), error_names=list(ERROR_NAMES),
                errors=np.array([v(x) for x in err["x"] + err["drift_rps"] + err["accel_error_mps2"]], dtype=np.float64))
            clock = T["rosgraph_msgs/msg/Clock"](clock=h.stamp)
            twin["nav"] = dict(nav, t_s=t)
            ns = ns_of(float(nav["t_s"]))
            return [("/clock", clock, ns, None), ("/sim/truth", m, ns, twin)]
        raise ValueError(f"unknown record kind {k!r}")


ERROR_NAMES = ("dvx", "dvy", "alpha", "beta", "psi", "dlat", "dlon", "drift_x", "drift_y", "drift_z",
               "accel_err_x", "accel_err_y")

TOPIC_TYPES = {
    "/ins/solution": f"{PKG}/msg/InsSolution",
    "/gnss/velocity": "geometry_msgs/msg/TwistWithCovarianceStamped",
    "/doppler/velocity": f"{PKG}/msg/DopplerVelocity",
    "/gyro/precession_angles": f"{PKG}/msg/PrecessionAngles",
    "/gnss/fix": "sensor_msgs/msg/NavSatFix",
    "/sim/truth": f"{PKG}/msg/SimTruth",
    "/clock": "rosgraph_msgs/msg/Clock",
}
