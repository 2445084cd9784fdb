"""ament_python build of tire_terrain_ros (also installable with plain pip)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "tire_terrain_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.xml")),
    ],
    package_data={PACKAGE: ["py.typed", "ros/fastdds_writers.xml", "tools/data/cmu_smooth/*.csv", "tools/data/cmu_smooth/LICENSE",
                            "tools/data/cmu_smooth/PROVENANCE.md"]},
    python_requires=">=3.10",
    install_requires=["setuptools", "numpy", "scipy", "pyyaml", "matplotlib", "mcap", "numba>=0.60",
                      "dask[distributed]"],
    extras_require={
        "ros": ["ros-jazzy-rclpy", "ros-jazzy-common-interfaces", "ros-jazzy-rmw-fastrtps-cpp"],
        "test": ["pytest", "hypothesis", "rosbags", "colcon-common-extensions"],
        "sim": ["mujoco>=3.1"],
    },
    zip_safe=True,
    maintainer="tire_terrain_ros maintainers",
    maintainer_email="maintainers@tire-terrain-ros.invalid",
    description="Spoke-model tyre-terrain contact forces for ROS 2 vehicle simulation.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "tire_terrain_node = tire_terrain_ros.ros.node:main",
            "tire-terrain = tire_terrain_ros.cli:main",
            "mujoco_rover = tire_terrain_ros.tools.sim.bridge:main",
        ],
    },
)
