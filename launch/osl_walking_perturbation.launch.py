"""ros2 launch sea_control osl_walking_perturbation.launch.py: the run_osl_walking_perturbation scenario (see sea_control.bringup).

Generated from config/run_osl_walking_perturbation.yaml exactly as `sea_run` resolves it; on a Jazzy install
`sea_run config/run_osl_walking_perturbation.yaml` does the same and also waits for the end of the run.
"""
from typing import Any

from sea_control.bringup import launch_description


def generate_launch_description() -> Any:  # launch.LaunchDescription
    return launch_description("run_osl_walking_perturbation")
