"""The nodes of a ROS 2 XML launch file, started without launch_ros (not on PyPI).

``tire-terrain rover`` starts its processes from ``launch/rover.launch.xml`` through
this module, so the file ``ros2 launch`` runs and the command line are one description.
It reads the subset the bundled files use and refuses anything else by name:
``<launch>``, ``<arg name default>``, ``<node pkg exec name output on_exit>`` with
``<param from>`` (a parameter file, ``--params-file``) and ``<param name value>``
(``-p name:=value``, typed as YAML as ``ros2 launch`` does); substitutions
``$(var NAME)`` and ``$(find-pkg-share PKG)``. An executable is found as ``ros2 run``
does (``<prefix>/lib/<pkg>/<exec>``), else on ``PATH``, else from its package's entry point.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Mapping

import yaml

from ...errors import TireTerrainError
from ...jsontypes import JSON
from ...model.config import flatten

PACKAGE = "tire_terrain_ros"
_SUBST = re.compile(r"\$\(([a-z-]+)\s+([^)\s]+)\)")


class LaunchFileError(TireTerrainError, ValueError):
    """The launch file uses something this reader does not know, or lacks a value; the message says what."""


@dataclass
class NodeSpec:
    """One ``<node>`` of a launch file, substitutions resolved."""

    pkg: str
    exec: str
    name: str
    output: str = "log"
    on_exit: str = ""
    params_files: list[str] = field(default_factory=list)
    params: list[tuple[str, str]] = field(default_factory=list)  # (name, value text)

    def ros_args(self) -> list[str]:
        """The ``--ros-args`` part of the command line."""
        out = ["--ros-args", "-r", f"__node:={self.name}"]
        for path in self.params_files:
            out += ["--params-file", path]
        for name, value in self.params:
            out += ["-p", f"{name}:={value}"]
        return out

    def command(self) -> list[str]:
        return [*find_executable(self.pkg, self.exec), *self.ros_args()]

    def parameters(self) -> dict[str, JSON]:
        """The node's parameters as it receives them: files in order (``/**`` then its own
        section), then the single values (later ones win)."""
        flat: dict[str, JSON] = {}
        for path in self.params_files:
            try:
                doc = yaml.safe_load(Path(path).read_text())
            except (OSError, yaml.YAMLError) as exc:
                raise LaunchFileError(f"node {self.name}: cannot read parameter file {path} ({exc})") from None
            for key in ("/**", self.name, f"/{self.name}"):
                section = doc.get(key) if isinstance(doc, Mapping) else None
                if isinstance(section, Mapping) and isinstance(section.get("ros__parameters"), Mapping):
                    flat.update(flatten(section["ros__parameters"]))
        for name, value in self.params:
            flat[name] = yaml.safe_load(value) if value != "" else ""
        return flat


def package_share(pkg: str) -> Path:
    """``$(find-pkg-share pkg)``: this package's source tree when it runs from one, else the ament index.

    Raises:
        LaunchFileError: the package is not found.
    """
    if pkg == PACKAGE:
        source = Path(__file__).resolve().parents[3]
        if (source / "package.xml").is_file() and (source / "launch").is_dir():
            return source
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        raise LaunchFileError(f"cannot find package {pkg}: ament_index_python is not installed") from None
    try:
        return Path(get_package_share_directory(pkg))
    except PackageNotFoundError:
        raise LaunchFileError(f"package {pkg} is not in AMENT_PREFIX_PATH "
                              f"({os.environ.get('AMENT_PREFIX_PATH', '')!r})") from None


def find_executable(pkg: str, exe: str) -> list[str]:
    """The command that runs ``exe`` of ``pkg``.

    Raises:
        LaunchFileError: none of the three places has it.
    """
    try:
        from ament_index_python.packages import get_package_prefix

        installed = Path(get_package_prefix(pkg)) / "lib" / pkg / exe
        if installed.is_file() and os.access(installed, os.X_OK):
            return [str(installed)]
    except Exception:  # noqa: BLE001 - no index or not in it: look further
        pass
    on_path = shutil.which(exe)
    if on_path:
        return [on_path]
    for entry in metadata.entry_points(group="console_scripts"):
        if entry.name == exe and entry.module.split(".")[0] == pkg:
            code = f"import sys; from {entry.module} import {entry.attr}; sys.exit({entry.attr}())"
            return [sys.executable, "-c", code]
    raise LaunchFileError(f"executable {exe} of package {pkg} not found (lib/{pkg}/, PATH, entry points)")


def _substitute(text: str, args: Mapping[str, str], where: str) -> str:
    def one(match: re.Match[str]) -> str:
        kind, value = match.group(1), match.group(2)
        if kind == "var":
            if value not in args:
                raise LaunchFileError(f"{where}: $(var {value}) is not an <arg> of the file")
            return args[value]
        if kind == "find-pkg-share":
            return str(package_share(value))
        raise LaunchFileError(f"{where}: substitution $({kind} ...) is not supported here")
    out = _SUBST.sub(one, text)
    if "$(" in out:
        raise LaunchFileError(f"{where}: cannot read the substitution in {text!r}")
    return out


def load(path: str | Path, args: Mapping[str, str] | None = None) -> list[NodeSpec]:
    """The nodes of launch file ``path`` with launch arguments ``args`` (``name:=value`` on ``ros2 launch``).

    Raises:
        LaunchFileError: an unknown element, attribute, argument or substitution, or a missing value.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise LaunchFileError(f"{path}: cannot read ({exc})") from None
    if root.tag != "launch":
        raise LaunchFileError(f"{path}: the root element is <{root.tag}>, not <launch>")
    given = dict(args or {})
    values: dict[str, str] = {}
    nodes: list[NodeSpec] = []
    declared = {el.get("name") for el in root if el.tag == "arg"}
    unknown = sorted(set(given) - declared)
    if unknown:
        raise LaunchFileError(f"{path}: no <arg> named {unknown} (known: {sorted(n for n in declared if n)})")
    for el in root:
        where = f"{path.name}: <{el.tag} name={el.get('name')!r}>"
        if el.tag == "arg":
            _only(el, {"name", "default", "description"}, where)
            name = el.get("name")
            if not name:
                raise LaunchFileError(f"{where}: an <arg> needs a name")
            if name in given:
                values[name] = given[name]
            elif el.get("default") is not None:
                values[name] = _substitute(el.get("default", ""), values, where)
            else:
                raise LaunchFileError(f"{path}: argument {name} has no default: pass {name}:=VALUE")
        elif el.tag == "node":
            _only(el, {"pkg", "exec", "name", "output", "on_exit"}, where)
            spec = NodeSpec(pkg=_substitute(el.get("pkg", ""), values, where),
                            exec=_substitute(el.get("exec", ""), values, where),
                            name=_substitute(el.get("name", el.get("exec", "")), values, where),
                            output=el.get("output", "log"), on_exit=el.get("on_exit", ""))
            for param in el:
                pwhere = f"{where} <{param.tag}>"
                if param.tag != "param":
                    raise LaunchFileError(f"{pwhere}: only <param> is supported inside <node>")
                if param.get("from") is not None:
                    _only(param, {"from"}, pwhere)
                    spec.params_files.append(_substitute(param.get("from", ""), values, pwhere))
                else:
                    _only(param, {"name", "value"}, pwhere)
                    spec.params.append((param.get("name", ""), _substitute(param.get("value", ""), values, pwhere)))
            nodes.append(spec)
        else:
            raise LaunchFileError(f"{where}: element <{el.tag}> is not supported here")
    return nodes


def _only(el: ET.Element, allowed: set[str], where: str) -> None:
    extra = sorted(set(el.attrib) - allowed)
    if extra:
        raise LaunchFileError(f"{where}: attribute(s) {extra} not supported (known: {sorted(allowed)})")


class Processes:
    """The nodes of a launch file as child processes, each writing to ``<log_dir>/<name>.log``."""

    def __init__(self, nodes: list[NodeSpec], log_dir: str | Path, env: Mapping[str, str] | None = None,
                 cwd: str | Path | None = None) -> None:
        self.nodes = nodes
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.procs: list[subprocess.Popen[bytes]] = []
        self.cpu_s: dict[str, float] = {}  # user + system CPU time of each ended node
        self.cpu_samples: dict[str, list[tuple[float, float]]] = {n.name: [] for n in nodes}  # (time, CPU s)
        self._logs = []
        commands = [node.command() for node in nodes]  # every executable found before any starts
        try:
            for node, command in zip(nodes, commands):
                log = (self.log_dir / f"{node.name}.log").open("wb")
                self._logs.append(log)
                self.procs.append(subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT,
                                                   env=dict(env) if env is not None else None, cwd=cwd))
        except OSError:
            self.stop()
            raise

    def wait(self, timeout_s: float | None = None) -> dict[str, int | None]:
        """Until a node marked ``on_exit="shutdown"`` ends (or all end, or the timeout), then stop the rest."""
        end = None if timeout_s is None else time.monotonic() + timeout_s
        try:
            while True:
                self._sample_cpu()
                done = [self._reap(n, p) for n, p in zip(self.nodes, self.procs)]
                if all(done) or any(d and n.on_exit == "shutdown" for d, n in zip(done, self.nodes)):
                    break
                if end is not None and time.monotonic() > end:
                    break
                time.sleep(0.05)
        finally:
            self.stop()
        return {n.name: p.returncode for n, p in zip(self.nodes, self.procs)}

    def _sample_cpu(self) -> None:
        """Each running node's CPU time so far (Linux ``/proc/<pid>/stat``; nothing elsewhere)."""
        tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
        for node, proc in zip(self.nodes, self.procs):
            if proc.returncode is not None:
                continue
            try:
                fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                continue
            self.cpu_samples[node.name].append((time.time(), (int(fields[11]) + int(fields[12])) / tick))

    def cpu_between(self, name: str, start_s: float, end_s: float) -> float | None:
        """CPU seconds node ``name`` used between two wall times (``time.time()``), from the samples."""
        samples = self.cpu_samples.get(name, [])
        inside = [(t, c) for t, c in samples if start_s <= t <= end_s]
        if len(inside) < 2 or inside[-1][0] - inside[0][0] < 0.5 * (end_s - start_s):
            return None
        (t0, c0), (t1, c1) = inside[0], inside[-1]
        return (c1 - c0) * (end_s - start_s) / (t1 - t0)

    def _reap(self, node: NodeSpec, proc: subprocess.Popen[bytes]) -> bool:
        """Whether the process has ended; reaps it with its CPU time (``os.wait4``)."""
        if proc.returncode is not None:
            return True
        try:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        except ChildProcessError:
            return proc.poll() is not None
        if pid == 0:
            return False
        proc.returncode = os.waitstatus_to_exitcode(status)
        self.cpu_s[node.name] = usage.ru_utime + usage.ru_stime
        return True

    def stop(self, timeout_s: float = 20.0) -> None:
        """SIGINT every node still running (SIGKILL after ``timeout_s``)."""
        for node, p in zip(self.nodes, self.procs):
            if not self._reap(node, p):
                p.send_signal(signal.SIGINT)
        end = time.monotonic() + timeout_s
        for node, p in zip(self.nodes, self.procs):
            while not self._reap(node, p):
                if time.monotonic() > end:
                    p.kill()
                    end = time.monotonic() + 5.0
                time.sleep(0.02)
        for log in self._logs:
            log.close()

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")
