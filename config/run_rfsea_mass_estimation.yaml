# sea_run scenario: the RFSEA load-change experiment (paper 000, Sec. IV, Fig. 10) through the node graph.
# Node sections come from sea_control.experiments.rfsea_mass_estimation's tables and params file
# (config/rfsea_mass_estimation.yaml); see sea_control.bringup._map_rfsea for the mapping.
#   sea_run config/run_rfsea_mass_estimation.yaml [--set sea_run.configuration=decreasing] [--set state_estimator.estimator=lms]
sea_run:
  ros__parameters:
    experiment: rfsea_mass_estimation
    params_file: rfsea_mass_estimation
    configuration: increasing      # increasing | decreasing | increasing_without | decreasing_without | unloaded | calibration
    model: rfsea_linkage
    trajectory: rfsea_mass_estimation
    nodes: [plant_sim, gait_trajectory, state_estimator, impedance_controller, dob, recorder]
    mode: lockstep
    executor: events
    duration_s: 0.0
