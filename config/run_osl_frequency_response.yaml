# sea_run scenario: the OSL frequency-response test (paper 001, Table III) through the node graph.
# The node sections come from the offline experiment's own tables and params file
# (config/osl_frequency_response.yaml over config/osl_testbed.yaml); sections below override them.
#   sea_run config/run_osl_frequency_response.yaml [--single-process] [--set dob.f_q_hz=20] [--out DIR]
sea_run:
  ros__parameters:
    experiment: osl_frequency_response
    params_file: osl_frequency_response
    configuration: dob_on          # dob_off | dob_paper | dob_on (our default design)
    model: osl_testbed
    trajectory: osl_frequency_response
    nodes: [plant_sim, gait_trajectory, fsf_controller, dob, recorder]
    mode: lockstep
    executor: events
    duration_s: 0.0                # 0: the whole wavelet schedule
