"""A small `ros2 launch` for YAML launch descriptions: start nodes, prefix output, stop cleanly.

Why: demos and integration tests start the simulator and the node the way a ROS 2 user would
(executable + parameter files + remappings) without a ROS 2 install. Format:

    launch:
      - arg: {name: scenario, default: config/scenarios/straight.yaml}
      - node:
          executable: target/release/platform_sim   # path or name on PATH
          name: platform_sim                         # -> --ros-args -r __node:=platform_sim
          namespace: /sim                            # -> -r __ns:=/sim
          parameters: [config/platform_sim.yaml, {rate_hz: 50}]   # files -> --params-file, dicts -> -p
          arguments: []                              # before --ros-args
          remappings: {/a: /b}                       # -> -r /a:=/b (also a list of [from, to])
          env: {RUST_LOG: info}
          cwd: .
          required: true                             # its exit shuts everything down

Substitutions in strings: `$(env VAR default)`, `$(var name)` (launch args), `${VAR}`.
Shutdown (SIGINT/SIGTERM to the launcher, `.stop()`, or a required process exiting): SIGINT to every
child, wait `shutdown_timeout` (5 s), then SIGTERM, wait again, then SIGKILL. Children run in their
own process groups so the launcher controls that order.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Dict, List, Optional, Union

_SUB_RE = re.compile(r"\$\((env|var)\s+([A-Za-z_][A-Za-z0-9_]*)(?:\s+([^)]*))?\)|\$\{([A-Za-z_][A-Za-z0-9_]*)\}")


def substitute(text: Any, launch_args: Dict[str, str]) -> Any:
    if isinstance(text, dict):
        return {substitute(k, launch_args): substitute(v, launch_args) for k, v in text.items()}
    if isinstance(text, list):
        return [substitute(v, launch_args) for v in text]
    if not isinstance(text, str):
        return text

    def rep(m):
        if m.group(4):
            return os.environ.get(m.group(4), "")
        kind, name, default = m.group(1), m.group(2), m.group(3)
        if kind == "env":
            v = os.environ.get(name, default)
        else:
            v = launch_args.get(name, default)
        if v is None:
            raise KeyError(f"launch substitution $({kind} {name}) has no value")
        return v.strip() if isinstance(v, str) else str(v)

    return _SUB_RE.sub(rep, text)


def _param_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_param_value(x) if not isinstance(x, str) else repr(x) for x in v) + "]"
    return str(v)


def _flatten(prefix: str, d: Dict[str, Any], out: List[str]):
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            _flatten(key, v, out)
        else:
            out += ["-p", f"{key}:={_param_value(v)}"]


def node_command(spec: Dict[str, Any]) -> List[str]:
    """argv for one node entry: executable, arguments, then --ros-args ... ."""
    exe = spec["executable"]
    cmd = [exe] + [str(x) for x in spec.get("arguments", []) or []]
    ros: List[str] = []
    if spec.get("name"):
        ros += ["-r", f"__node:={spec['name']}"]
    if spec.get("namespace"):
        ros += ["-r", f"__ns:={spec['namespace']}"]
    for p in spec.get("parameters", []) or []:
        if isinstance(p, dict):
            _flatten("", p, ros)
        else:
            ros += ["--params-file", str(p)]
    remaps = spec.get("remappings", {}) or {}
    items = remaps.items() if isinstance(remaps, dict) else remaps
    for src, dst in items:
        ros += ["-r", f"{src}:={dst}"]
    for extra in spec.get("ros_arguments", []) or []:
        ros.append(str(extra))
    if ros:
        cmd += ["--ros-args"] + ros
    return cmd


class _Proc:
    def __init__(self, name: str, spec: Dict[str, Any], cmd: List[str], out):
        self.name = name
        self.spec = spec
        self.cmd = cmd
        self.required = bool(spec.get("required", False))
        env = dict(os.environ)
        env.update({str(k): str(v) for k, v in (spec.get("env") or {}).items()})
        env.setdefault("PYTHONUNBUFFERED", "1")
        self.popen = subprocess.Popen(
            cmd, cwd=spec.get("cwd") or None, env=env, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
        self.pid = self.popen.pid
        self._out = out
        self.reader = threading.Thread(target=self._pump, name=f"launch-{name}", daemon=True)
        self.reader.start()

    def _pump(self):
        for raw in iter(self.popen.stdout.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\n")
            self._out(f"[{self.name}] {line}")
        self.popen.stdout.close()

    def signal(self, sig):
        if self.popen.poll() is None:
            try:
                os.killpg(self.pid, sig)
            except ProcessLookupError:
                pass


class LaunchHandle:
    """Running launch: .wait(timeout=None) -> rc, .stop(), .returncodes {name: rc or None}."""

    def __init__(self, entries: List[Dict[str, Any]], shutdown_timeout: float = 5.0,
                 out=None):
        self.shutdown_timeout = float(shutdown_timeout)
        self._lock = threading.Lock()
        self._print_lock = threading.Lock()
        self._stream = out or sys.stdout
        self._stopping = threading.Event()
        self._done = threading.Event()
        self.procs: List[_Proc] = []
        self.failed_required: List[str] = []
        names = set()
        try:
            for spec in entries:
                name = spec.get("name") or os.path.basename(spec["executable"])
                base, i = name, 1
                while name in names:
                    i += 1
                    name = f"{base}-{i}"
                names.add(name)
                cmd = node_command(spec)
                p = _Proc(name, spec, cmd, self._print)
                self._info(f"[{name}]: process started with pid [{p.pid}]")
                self.procs.append(p)
        except Exception:
            self._stop_all()
            raise
        self._monitor = threading.Thread(target=self._watch, name="launch-monitor", daemon=True)
        self._monitor.start()

    def _print(self, line: str):
        with self._print_lock:
            try:
                self._stream.write(line + "\n")
                self._stream.flush()
            except ValueError:
                pass

    def _info(self, msg: str, level: str = "INFO"):
        self._print(f"[{level}] [launch]: {msg}" if not msg.startswith("[") else f"[{level}] {msg}")

    @property
    def returncodes(self) -> Dict[str, Optional[int]]:
        return {p.name: p.popen.poll() for p in self.procs}

    def _report_exit(self, p: _Proc):
        rc = p.popen.returncode
        if rc == 0:
            self._info(f"[{p.name}]: process has finished cleanly [pid {p.pid}]")
        else:
            self._info(f"[{p.name}]: process has died [pid {p.pid}, exit code {rc}, "
                       f"cmd '{shlex.join(p.cmd)}']", "ERROR")

    def _watch(self):
        reported = set()
        while True:
            for p in self.procs:
                if p.name not in reported and p.popen.poll() is not None:
                    reported.add(p.name)
                    p.reader.join(1.0)
                    self._report_exit(p)
                    if p.required and not self._stopping.is_set():
                        if p.popen.returncode != 0:
                            self.failed_required.append(p.name)
                        self._info(f"required process [{p.name}] exited: shutting down")
                        threading.Thread(target=self._stop_all, daemon=True).start()
            if len(reported) == len(self.procs):
                break
            time.sleep(0.05)
        self._done.set()

    def _wait_all(self, deadline: float) -> bool:
        for p in self.procs:
            left = deadline - time.monotonic()
            try:
                p.popen.wait(timeout=max(0.0, left))
            except subprocess.TimeoutExpired:
                return False
        return True

    def _stop_all(self):
        with self._lock:
            if self._stopping.is_set():
                return
            self._stopping.set()
        for sig, name in ((signal.SIGINT, "SIGINT"), (signal.SIGTERM, "SIGTERM")):
            alive = [p for p in self.procs if p.popen.poll() is None]
            if not alive:
                return
            for p in alive:
                if sig != signal.SIGINT:
                    self._info(f"[{p.name}]: sending {name} after {self.shutdown_timeout} s",
                               "WARNING")
                p.signal(sig)
            if self._wait_all(time.monotonic() + self.shutdown_timeout):
                return
        for p in self.procs:
            if p.popen.poll() is None:
                self._info(f"[{p.name}]: sending SIGKILL", "ERROR")
                p.signal(signal.SIGKILL)
        self._wait_all(time.monotonic() + 5.0)

    def stop(self) -> int:
        """SIGINT all, escalate after the timeout; wait for exit; return the launch exit code."""
        self._stop_all()
        return self.wait()

    def wait(self, timeout: Optional[float] = None) -> Optional[int]:
        """Wait until every process exited. Returns None on timeout, else exit_code()."""
        if not self._done.wait(timeout):
            return None
        return self.exit_code()

    def exit_code(self) -> int:
        """1 if a required process exited non-zero on its own (not because we stopped it)."""
        return 1 if self.failed_required else 0

    def running(self) -> bool:
        return not self._done.is_set()


def load_description(desc: Union[str, os.PathLike, Dict[str, Any]],
                     extra_args: Optional[Union[Dict[str, str], List[str]]] = None
                     ) -> List[Dict[str, Any]]:
    """Parse a YAML launch file (or an already loaded dict) into node entries."""
    if isinstance(desc, (str, os.PathLike)):
        import yaml
        with open(desc, encoding="utf-8") as f:
            data = yaml.safe_load(f)
    else:
        data = desc
    if isinstance(data, dict):
        items = data.get("launch", [])
    else:
        items = data or []
    args: Dict[str, str] = {}
    if isinstance(extra_args, dict):
        given = {str(k): str(v) for k, v in extra_args.items()}
    else:
        given = {}
        for a in extra_args or []:
            if ":=" not in a:
                raise ValueError(f"launch argument {a!r}: expected name:=value")
            k, v = a.split(":=", 1)
            given[k] = v
    nodes: List[Dict[str, Any]] = []
    for item in items:
        if not isinstance(item, dict) or len(item) != 1:
            raise ValueError(f"launch entry must be {{node: ...}} or {{arg: ...}}: {item!r}")
        kind, body = next(iter(item.items()))
        if kind == "arg":
            name = body["name"]
            if name in given:
                args[name] = given[name]
            elif "default" in body:
                args[name] = str(substitute(body["default"], args))
            else:
                raise ValueError(f"launch argument {name!r} is required")
        elif kind in ("node", "executable"):
            spec = substitute(dict(body), {**args, **given})
            if kind == "executable" and "cmd" in spec:
                parts = shlex.split(spec["cmd"]) if isinstance(spec["cmd"], str) else spec["cmd"]
                spec["executable"], spec["arguments"] = parts[0], parts[1:]
            if "executable" not in spec:
                raise ValueError(f"node entry needs an executable: {body!r}")
            nodes.append(spec)
        else:
            raise ValueError(f"unknown launch entry {kind!r}")
    return nodes


def launch(description_path_or_dict, extra_args=None, shutdown_timeout: float = 5.0,
           out=None) -> LaunchHandle:
    """Start every node of the description; returns at once with a LaunchHandle."""
    return LaunchHandle(load_description(description_path_or_dict, extra_args),
                        shutdown_timeout=shutdown_timeout, out=out)


def main_from_args(a) -> int:
    handle = launch(a.file, a.launch_args, shutdown_timeout=a.shutdown_timeout)
    stop_requested = threading.Event()

    def on_signal(signum, _frame):
        if not stop_requested.is_set():
            stop_requested.set()
            handle._info(f"caught {signal.Signals(signum).name}: stopping", "WARNING")
            threading.Thread(target=handle._stop_all, daemon=True).start()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    while True:
        rc = handle.wait(0.2)
        if rc is not None:
            return rc


def main(argv=None) -> int:
    import argparse
    p = argparse.ArgumentParser(prog="navros.launch")
    p.add_argument("file")
    p.add_argument("launch_args", nargs="*")
    p.add_argument("--shutdown-timeout", type=float, default=5.0)
    return main_from_args(p.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
