"""``tire-terrain bench --node``: the node with 4 wheels x 360 spokes at 1 kHz, driven over DDS.

The node runs as a subprocess (own domain, this host only); this process is the driver
(:mod:`.driver`): it publishes the wheel state at :data:`~.driver.INPUT_RATE_HZ` and
receives every wrench. Latency is the wall time from publishing a probe input to
receiving the first wrench with its load, i.e. the first wrench whose step used that
input (DDS both ways, the wait for the next step, the step and the publish). Node and
driver share the host clock, so a wrench's arrival minus its stamp is its publish
lateness plus transport. ``--null-model`` runs the node with a stand-in model
(:mod:`.null_model`) to show the node's own costs; :mod:`.figures` computes and prints
the figures, including the drift over a long (soak) run.

One run measures the node in both stepping modes, one after the other, each in a node of
its own for ``duration`` seconds: on its step timer (``lockstep`` false: a step runs at
its due time, so an input waits 0 to 1 period for it) and in lock-step (the input that
completes a set runs the next step at once).
"""
from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context

from ...ros.messages import diagnostic_values, stamp_ns
from ...ros.dds import use_writer_profile
from ...ros.spin import make_executor
from ..demo.processes import DemoError, child_env, start_node, stop
from .driver import WARMUP_S, Driver, bench_params, proc_sample
from .figures import Figures, figures, format_figures, probe_loads
from .stages import format_stages, stage_figures
from .traced_node import MODEL_ENV, TRACE_ENV

NULL_NODE = "tire_terrain_ros.tools.bench_node.null_model"
TRACED_NODE = "tire_terrain_ros.tools.bench_node.traced_node"
#: The stepping modes measured, by name: the node's ``lockstep`` parameter.
MODES = {"timer": False, "lockstep": True}


def main(config_path: str, duration_s: float = 60.0, as_json: bool = False, null_model: bool = False,
         modes: tuple[str, ...] = tuple(MODES), cpu_wake_latency_us: int = -1, stages: bool = False) -> int:
    """Run the benchmark in each of ``modes`` and print the figures next to their targets; 0 when all ran.

    With ``null_model`` the node steps :class:`~.null_model.NullWheels`: what remains is the
    node's own cost (inputs, publishing, executor, diagnostics). ``cpu_wake_latency_us`` is the
    node's parameter of that name (-1: the system's idle states). With ``stages`` the node is
    :mod:`.traced_node` and each mode's figures are followed by the latency's stages
    (:mod:`.stages`; under ``"stages"`` in the JSON).
    """
    if duration_s < 5.0:
        raise ValueError(f"--duration {duration_s:g}: the node benchmark needs at least 5 s")
    unknown = [mode for mode in modes if mode not in MODES]
    if unknown or not modes:
        raise ValueError(f"modes {list(modes)}: each must be one of {', '.join(MODES)}")
    results: dict[str, Figures] = {}
    for mode in modes:
        result = _run(config_path, duration_s, null_model, MODES[mode], cpu_wake_latency_us, stages)
        if result is None:
            return 2
        results[mode] = result
        if not as_json:
            print(format_figures(result), flush=True)
            if stages:
                print(format_stages(result["stages"]), flush=True)  # type: ignore[typeddict-item]
    if as_json:
        print(json.dumps(results, indent=2))
    return 0


def _run(config_path: str, duration_s: float, null_model: bool, lockstep: bool,
         cpu_wake_latency_us: int = -1, stages: bool = False) -> Figures | None:
    """One node, one mode: its figures, or None (said why) when the node did not start."""
    params, tire = bench_params(config_path, lockstep, cpu_wake_latency_us)
    domain = os.getpid() % 100 + 1
    os.environ.update({k: v for k, v in child_env(domain).items() if k.startswith("ROS_")})
    with tempfile.TemporaryDirectory(prefix="bench_node_") as tmp_dir:
        tmp = Path(tmp_dir)
        (tmp / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
        trace = tmp / "trace.npz"
        if stages:
            os.environ.update({TRACE_ENV: str(trace), MODEL_ENV: "null" if null_model else "spoke"})
        proc = start_node(tmp / "params.yaml", domain, tmp / "node.log",
                          TRACED_NODE if stages else NULL_NODE if null_model else "tire_terrain_ros.ros.node")
        use_writer_profile()  # the driver publishes 1800 inputs a second: its writers tuned as the node's
        context = Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node("tire_terrain_bench_driver", context=context)
        executor = make_executor(context)  # the node's: the driver's 4 kHz of wrenches take less of the CPU
        executor.add_node(node)
        diags: list[tuple[int, dict[str, str]]] = []

        def on_diag(msg: DiagnosticArray) -> None:
            for status in msg.status:
                if status.name.endswith(": stepping"):
                    diags.append((stamp_ns(msg.header.stamp), diagnostic_values(status)))
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
        samples: list[tuple[float, float, float, float]] = []
        try:
            driver = Driver(node, tire)
            deadline = time.monotonic() + 30.0
            while not driver.ready():
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise DemoError(f"the node did not start:\n{(tmp / 'node.log').read_text()[-2000:]}")
                executor.spin_once(timeout_sec=0.05)
            end_warmup = time.monotonic() + WARMUP_S
            while time.monotonic() < end_warmup:
                executor.spin_once(timeout_sec=0.01)
            begin_ns, begin = time.time_ns(), time.monotonic()
            next_sample = begin
            while (now := time.monotonic()) < begin + duration_s:
                if now >= next_sample:
                    samples.append(proc_sample(proc.pid))
                    next_sample += 1.0
                executor.spin_once(timeout_sec=0.005)
            samples.append(proc_sample(proc.pid))
            end_ns = time.time_ns()
            settle = time.monotonic() + 0.3
            while time.monotonic() < settle:
                executor.spin_once(timeout_sec=0.01)
        except DemoError as exc:
            print(f"tire-terrain bench --node: {exc}")
            return None
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
            stop(proc)
            for key in (TRACE_ENV, MODEL_ENV):
                os.environ.pop(key, None)
        result = figures(driver, diags, samples, tire, (begin_ns, end_ns), duration_s, null_model, lockstep)
        if stages:
            result["stages"] = stage_figures(  # type: ignore[typeddict-unknown-key]
                driver, probe_loads(driver, tire, null_model), (begin_ns, end_ns), trace)
    return result
