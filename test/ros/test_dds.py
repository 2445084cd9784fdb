"""The node process's Fast DDS writer profile: used only where nothing else is configured."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from tire_terrain_ros.ros.dds import PROFILE_ENV, WRITER_PROFILE, use_writer_profile

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_the_profile_is_used_when_nothing_is_configured() -> None:
    env: dict[str, str] = {}
    assert use_writer_profile(env) == WRITER_PROFILE and env[PROFILE_ENV] == WRITER_PROFILE
    env = {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"}
    assert use_writer_profile(env) == WRITER_PROFILE


def test_a_site_profile_wins_and_other_middlewares_are_left_alone(tmp_path: Path) -> None:
    own = str(tmp_path / "site.xml")
    env = {PROFILE_ENV: own}
    assert use_writer_profile(env) == own and env == {PROFILE_ENV: own}
    env = {"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}
    assert use_writer_profile(env) is None and PROFILE_ENV not in env


def test_the_profile_sets_only_the_writers_nack_suppression() -> None:
    """A default data-writer profile whose only setting is a 5 ms NACK suppression: no QoS that ROS sets."""
    root = ET.parse(WRITER_PROFILE).getroot()
    writers = root.findall("f:profiles/f:data_writer", NS)
    assert len(writers) == 1 and writers[0].get("is_default_profile") == "true"
    assert [child.tag.split("}")[1] for child in writers[0]] == ["times"]
    duration = writers[0].find("f:times/f:nackSupressionDuration", NS)
    assert (int(duration.find("f:sec", NS).text), int(duration.find("f:nanosec", NS).text)) == (0, 5_000_000)
    assert root.findall("f:profiles/*", NS) == writers  # no participant, reader or transport settings
