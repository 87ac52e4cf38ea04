# sea_run scenario: the OSL walking perturbation test (paper 001, (34)-(37)) through the node graph.
# The node sections come from the offline experiment's own tables and params file
# (config/osl_walking_perturbation.yaml over config/osl_testbed.yaml); sections below override them.
#   sea_run config/run_osl_walking_perturbation.yaml [--single-process] [--set dob.f_q_hz=20] [--out DIR]
sea_run:
  ros__parameters:
    experiment: osl_walking_perturbation
    params_file: osl_walking_perturbation
    configuration: dob_on          # dob_off | dob_paper | dob_on (our default design)
    model: osl_testbed
    trajectory: osl_walking_perturbation
    nodes: [plant_sim, gait_trajectory, fsf_controller, dob, recorder]
    mode: lockstep
    executor: events
    duration_s: 0.0                # 0: experiment.strides strides
