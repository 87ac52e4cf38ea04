"""ament_python setup for sea_control.

``colcon build`` on a ROS 2 Jazzy install uses this file exactly as it is; on a
machine without ROS, ``pip install -e '.[ros]'`` pulls the Jazzy PyPI wheels
through the ``ros`` extra (kept out of ``install_requires`` so that a pip install
on a real Jazzy machine never shadows ``/opt/ros/jazzy``'s rclpy).
"""
from glob import glob

from setuptools import find_packages, setup

package_name = "sea_control"

NODES = [
    "plant_sim",
    "state_estimator",
    "dob",
    "fsf_controller",
    "impedance_controller",
    "gait_trajectory",
    "recorder",
]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(include=["sea_control", "sea_control.*", "sea_sim", "sea_sim.*"]),
    package_data={"sea_control": ["data/gait/*.csv", "data/gait/*.txt"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/msg_configs", glob("msg_configs/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    python_requires=">=3.11",  # tested on 3.11 (make test-main) and 3.12 (make test-compat, as on Jazzy)
    install_requires=["numpy>=1.26", "scipy>=1.11", "PyYAML>=6.0", "setuptools"],
    extras_require={
        # The ROS 2 Jazzy PyPI wheels: only for machines without /opt/ros/jazzy.
        "ros": [
            "ros-jazzy-rclpy[fastrtps]",
            "ros-jazzy-common-interfaces",
        ],
        # Bag writing/reading and plots (apt has no rosbags; pip it on Jazzy too).
        "bags": ["rosbags>=0.10", "mcap>=1.1", "matplotlib>=3.6"],
        "dev": ["pytest>=7", "pytest-timeout>=2.1", "pyflakes>=3", "colcon-core", "colcon-python-setup-py"],
    },
    zip_safe=True,
    maintainer="sea_control maintainers",
    maintainer_email="sea-control@example.com",
    description="SEA prosthetic joint control: DOB + FSF compliance shaping, RLS mass-independent impedance control.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            f"{name}=sea_control.nodes.{name}:main" for name in NODES
        ]
        + [
            "sea_experiment=sea_control.experiments.cli:main",
            "sea_run=sea_control.bringup:main",
            "sea_analyze=sea_control.analysis.cli:main",
            "sea_replay=sea_control.analysis.replay:main",
        ],
    },
)
