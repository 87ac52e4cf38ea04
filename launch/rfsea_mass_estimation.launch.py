"""ros2 launch sea_control rfsea_mass_estimation.launch.py: the run_rfsea_mass_estimation scenario (see sea_control.bringup).

Generated from config/run_rfsea_mass_estimation.yaml exactly as `sea_run` resolves it; on a Jazzy install
`sea_run config/run_rfsea_mass_estimation.yaml` does the same and also waits for the end of the run.
"""
from typing import Any

from sea_control.bringup import launch_description


def generate_launch_description() -> Any:  # launch.LaunchDescription
    return launch_description("run_rfsea_mass_estimation")
