"""`ros2`-shaped command line: topic list / echo / pub / hz, param list / get / set / describe, and launch.

Why: users of the node inspect it with `ros2 topic ...` habits; a machine with the PyPI Jazzy
wheels (scripts/jazzy_env.sh) has rclpy but no ros2cli, so this gives the same commands and output
shapes over real rclpy (Fast DDS, loopback by default: navros._rclpy). Run as
`scripts/navros_cli topic echo /nav/corrected` (it re-runs itself under target/jazzy-venv when the
python3 on the PATH has no rclpy); `scripts/navros_cli hermetic -- CMD...` runs CMD in a private
network namespace (same as `python3 -m navros.hermetic -- CMD`).

Discovery (`topic list`, echo/hz without TYPE) is rclpy's graph, so it sees any ROS 2 peer,
including the Rust nodes. `param` calls the rcl_interfaces services with rclpy's clients
(navros.params; nav_correction_node answers them, and rmw_cyclonedds_cpp's clients too).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Dict, List, Optional, Set, Tuple


def _navros():
    import navros
    return navros


# ---------------------------------------------------------------------------------------------
# discovery


def _discover(node, spin_time: float) -> Dict[str, Set[str]]:
    """topic name -> set of ROS type names seen in publications and subscriptions (rclpy's graph)."""
    navros = _navros()
    navros.spin_until(node, lambda: False, spin_time)
    return {n: set(ts) for n, ts in node._node.get_topic_names_and_types()}


def _publication_type(node, topic: str, timeout: float) -> Optional[str]:
    navros = _navros()
    found: List[str] = []

    def seen():
        found[:] = [i.topic_type for i in node._node.get_publishers_info_by_topic(topic)]
        return bool(found)
    return found[0] if navros.spin_until(node, seen, timeout) else None


def _start(name: str):
    import os
    os.environ["NAVROS_BACKEND"] = "rclpy"     # the CLI is rclpy's (the legacy Cyclone API is not)
    navros = _navros()
    navros.init()
    return navros, navros.create_node(name)


def _abs(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


# ---------------------------------------------------------------------------------------------
# commands


def cmd_list(a) -> int:
    navros, node = _start("_navros_topic_list")
    try:
        found = _discover(node, a.spin_time)
        for name in sorted(found):
            if a.show_types:
                print(f"{name} [{', '.join(sorted(found[name]))}]")
            else:
                print(name)
        sys.stdout.flush()
    finally:
        navros.shutdown()
    return 0


def _resolve_type(navros, node, topic: str, typ: Optional[str], timeout: float):
    if typ is None:
        typ = _publication_type(node, topic, timeout)
        if typ is None:
            print(f"WARNING: topic [{topic}] does not appear to be published yet; "
                  f"give its type explicitly", file=sys.stderr)
            return None
    return navros.get_message(typ)


def cmd_echo(a) -> int:
    from .msgutil import message_to_yaml
    navros, node = _start("_navros_topic_echo")
    topic = _abs(a.topic)
    try:
        cls = _resolve_type(navros, node, topic, a.type, a.timeout if a.timeout else 30.0)
        if cls is None:
            return 1
        count = 1 if a.once else a.times
        got = [0]
        def on_msg(msg):
            if count and got[0] >= count:
                return
            got[0] += 1
            sys.stdout.write(message_to_yaml(msg) + "---\n")
            sys.stdout.flush()
        node.create_subscription(cls, topic, on_msg, qos_depth=a.qos_depth)
        deadline = time.monotonic() + a.timeout if a.timeout else None
        while not count or got[0] < count:
            if deadline is not None and time.monotonic() >= deadline:
                return 0 if got[0] else 1
            navros.spin_once(node, 0.2)
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        navros.shutdown()


def _parse_values(text: str):
    import yaml
    values = yaml.safe_load(text) if text.strip() else {}
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise SystemExit(f"error: the message values must be a YAML mapping, got {text!r}")
    return values


def cmd_pub(a) -> int:
    from .msgutil import set_message_fields
    values = _parse_values(a.values)
    navros, node = _start("_navros_topic_pub")
    topic = _abs(a.topic)
    try:
        cls = navros.get_message(a.type)
        times = 1 if a.once else a.times
        wait_subs = a.wait_matching_subscriptions
        if wait_subs is None:
            wait_subs = 1 if times else 0
        pub = node.create_publisher(cls, topic, qos_depth=a.qos_depth)
        if wait_subs:
            print(f"Waiting for at least {wait_subs} matching subscription(s)...", flush=True)
            while pub.get_subscription_count() < wait_subs:
                time.sleep(0.05)
        print("publisher: beginning loop", flush=True)
        period = 1.0 / a.rate if a.rate > 0 else None
        n = 0
        next_t = time.monotonic()
        while not times or n < times:
            msg = cls()
            set_message_fields(msg, values, expand_header_auto=True, expand_time_now=True)
            pub.publish(msg)
            n += 1
            print(f"publishing #{n}: {msg!r}\n", flush=True)
            if times and n >= times:
                break
            if period is None:
                break
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        from rclpy.duration import Duration
        pub.wait_for_all_acked(Duration(seconds=a.keep_alive if a.keep_alive > 0 else 0.1))
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        navros.shutdown()


def _hz_line(stamps: List[float]) -> Optional[str]:
    if len(stamps) < 2:
        return None
    d = [b - a for a, b in zip(stamps, stamps[1:])]
    mean = sum(d) / len(d)
    if mean <= 0:
        return None
    std = math.sqrt(sum((x - mean) ** 2 for x in d) / len(d))
    return (f"average rate: {1.0 / mean:.3f}\n"
            f"\tmin: {min(d):.3f}s max: {max(d):.3f}s std dev: {std:.5f}s window: {len(stamps)}")


def cmd_hz(a) -> int:
    navros, node = _start("_navros_topic_hz")
    topic = _abs(a.topic)
    try:
        cls = _resolve_type(navros, node, topic, a.type, 30.0)
        if cls is None:
            return 1
        stamps: List[float] = []
        def on_msg(_msg):
            stamps.append(time.monotonic())
            if len(stamps) > a.window + 1:
                del stamps[: len(stamps) - a.window - 1]
        node.create_subscription(cls, topic, on_msg, qos_depth=max(10, a.window))
        start = time.monotonic()
        next_print = start + 1.0
        while True:
            now = time.monotonic()
            if a.duration and now - start >= a.duration:
                break
            navros.spin_once(node, max(0.0, min(next_print - now, 0.1)))
            if time.monotonic() >= next_print:
                next_print += 1.0
                line = _hz_line(stamps[-(a.window + 1):] if len(stamps) > a.window else stamps)
                print(line if line else "no new messages", flush=True)
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        navros.shutdown()


def _param_client(a, name: str):
    from .params import ParameterClient
    navros, node = _start(name)
    c = ParameterClient(node, a.node, timeout_sec=a.timeout)
    if not c.wait_for_services(a.timeout):
        navros.shutdown()
        print(f"Node not found: no parameter services of {c.target} within {a.timeout} s", file=sys.stderr)
        return navros, None
    return navros, c


def _show(v) -> str:
    if isinstance(v, bool):
        return "True" if v else "False"
    return repr(v) if isinstance(v, list) else str(v)


def cmd_param_list(a) -> int:
    navros, c = _param_client(a, "_navros_param_list")
    if c is None:
        return 1
    try:
        from .params import TYPE_NAMES
        names, _ = c.list(a.prefixes or [])
        types = dict(zip(names, c.get_types(names))) if a.param_type else {}
        print(f"{c.target}:")
        for n in sorted(names):
            t = f" (type: {TYPE_NAMES.get(types[n], types[n])})" if a.param_type else ""
            print(f"  {n}{t}")
    finally:
        navros.shutdown()
    return 0


def cmd_param_get(a) -> int:
    from .params import TYPE_NAMES, type_of
    navros, c = _param_client(a, "_navros_param_get")
    if c is None:
        return 1
    try:
        (v,) = c.get([a.name])
        if v is None:
            print("Parameter not set.")
            return 1
        print(f"{TYPE_NAMES[type_of(v)].capitalize()} value is: {_show(v)}")
    finally:
        navros.shutdown()
    return 0


def cmd_param_set(a) -> int:
    import yaml
    navros, c = _param_client(a, "_navros_param_set")
    if c is None:
        return 1
    try:
        value = yaml.safe_load(a.value)  # as `ros2 param set` reads the value
        try:
            (ok, why), = c.set({a.name: value})
        except TypeError as e:  # a mapping, a mixed list: no ROS 2 parameter type holds it
            ok, why = False, str(e)
        print("Set parameter successful" if ok else f"Setting parameter failed: {why}")
        return 0 if ok else 1
    finally:
        navros.shutdown()


def cmd_param_describe(a) -> int:
    navros, c = _param_client(a, "_navros_param_describe")
    if c is None:
        return 1
    try:
        for d in c.describe(a.names):
            print(f"Parameter name: {d['name']}")
            print(f"  Type: {d['type_name']}")
            if d["description"]:
                print(f"  Description: {d['description']}")
            print("  Constraints:")
            if d["read_only"]:
                print("    Read only: true")
            if d["dynamic_typing"]:
                print("    Dynamic typing: true")
            if d["additional_constraints"]:
                print(f"    {d['additional_constraints']}")
    finally:
        navros.shutdown()
    return 0


def cmd_launch(a) -> int:
    from . import launch
    return launch.main_from_args(a)


# ---------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="navros_cli", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)

    topic = sub.add_parser("topic", help="topic tools").add_subparsers(dest="topic_cmd", required=True)

    ls = topic.add_parser("list", help="list discovered topics")
    ls.add_argument("-t", "--show-types", action="store_true")
    ls.add_argument("--spin-time", type=float, default=1.5)
    ls.set_defaults(func=cmd_list)

    echo = topic.add_parser("echo", help="print messages of a topic")
    echo.add_argument("topic")
    echo.add_argument("type", nargs="?")
    echo.add_argument("--once", action="store_true")
    echo.add_argument("-n", "--times", type=int, default=0)
    echo.add_argument("--timeout", type=float, default=0.0,
                      help="give up after S seconds (exit 1 if nothing arrived)")
    echo.add_argument("--qos-depth", type=int, default=10)
    echo.set_defaults(func=cmd_echo)

    pub = topic.add_parser("pub", help="publish messages")
    pub.add_argument("topic")
    pub.add_argument("type")
    pub.add_argument("values", nargs="?", default="{}")
    pub.add_argument("-r", "--rate", type=float, default=1.0)
    pub.add_argument("-1", "--once", action="store_true")
    pub.add_argument("-t", "--times", type=int, default=0)
    pub.add_argument("-w", "--wait-matching-subscriptions", type=int, default=None)
    pub.add_argument("--keep-alive", type=float, default=1.0,
                     help="after the last message, wait up to S s for acknowledgments")
    pub.add_argument("--qos-depth", type=int, default=10)
    pub.set_defaults(func=cmd_pub)

    hz = topic.add_parser("hz", help="print the publishing rate")
    hz.add_argument("topic")
    hz.add_argument("type", nargs="?")
    hz.add_argument("-w", "--window", type=int, default=10000)
    hz.add_argument("--duration", type=float, default=0.0, help="stop after S seconds")
    hz.set_defaults(func=cmd_hz)

    param = sub.add_parser("param", help="parameter tools (rcl_interfaces services)").add_subparsers(dest="param_cmd", required=True)
    for cmd, fn, hlp in (("list", cmd_param_list, "list a node's parameters"), ("get", cmd_param_get, "print a parameter's value"),
                         ("set", cmd_param_set, "set a parameter"), ("describe", cmd_param_describe, "describe parameters")):
        pp = param.add_parser(cmd, help=hlp)
        pp.add_argument("node")
        if cmd == "list":
            pp.add_argument("--param-prefixes", dest="prefixes", nargs="+", default=[])
            pp.add_argument("--param-type", action="store_true")
        elif cmd == "get":
            pp.add_argument("name")
        elif cmd == "set":
            pp.add_argument("name")
            pp.add_argument("value")
        else:
            pp.add_argument("names", nargs="+")
        pp.add_argument("--timeout", type=float, default=10.0)
        pp.set_defaults(func=fn)

    he = sub.add_parser("hermetic", help="run CMD in a fresh network namespace with lo up")
    he.add_argument("command", nargs=argparse.REMAINDER)
    he.set_defaults(func=lambda a: __import__("navros.hermetic").hermetic.main(a.command))

    la = sub.add_parser("launch", help="start processes from a YAML launch description")
    la.add_argument("file")
    la.add_argument("launch_args", nargs="*", help="name:=value launch arguments")
    la.add_argument("--shutdown-timeout", type=float, default=5.0)
    la.set_defaults(func=cmd_launch)
    return p


def main(argv: Optional[List[str]] = None) -> int:
    a = build_parser().parse_args(argv)
    try:
        return int(a.func(a) or 0)
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
