"""The node process's Fast DDS writer profile: reliable 1 kHz publishing at half the CPU.

A reliable Fast DDS writer schedules a NACK-suppression event for every sample it sends;
at the default duration of 0 its event thread wakes after each of the node's 4000
samples a second (4 wheels x 1 kHz). Measured on the 2-core test machine, four reliable
1 kHz WrenchStamped writers with one reader took 19.0 % of a core, 10.5 % with a 5 ms
suppression window, against 7.5 % best effort: all 40 000 samples arrived either way. A
sample lost on the way is then repaired 5 ms later instead of at once; a wrench stream
is not waited on, so nothing else changes for subscribers.

The profile (:data:`WRITER_PROFILE`, only writer timing: ROS QoS still sets reliability,
history, depth and durability) is used when the process runs Fast DDS (the Jazzy default
RMW) and names no profile file of its own: a ``FASTRTPS_DEFAULT_PROFILES_FILE`` that is
set wins, so a site's DDS configuration is never overridden.
"""
from __future__ import annotations

import os
from importlib.resources import files
from typing import MutableMapping

__all__ = ["PROFILE_ENV", "WRITER_PROFILE", "use_writer_profile"]

PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
WRITER_PROFILE = str(files(__package__) / "fastdds_writers.xml")
_FAST_DDS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


def use_writer_profile(environ: MutableMapping[str, str] = os.environ) -> str | None:
    """Point Fast DDS at :data:`WRITER_PROFILE` (call before ROS starts); returns the profile file now in
    effect (the node's or the environment's), or None when the RMW is not Fast DDS."""
    if environ.get("RMW_IMPLEMENTATION", "") not in _FAST_DDS:
        return None
    return environ.setdefault(PROFILE_ENV, WRITER_PROFILE)
