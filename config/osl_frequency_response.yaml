# Experiment osl_frequency_response (paper 001, Table III). The plant, FSF and
# DOB defaults come from config/osl_testbed.yaml (the calibrated testbed);
# values here override them; `sea_experiment ... --set section.param=value`
# overrides both.
experiment:
  ros__parameters:
    f_lo_hz: 0.5
    f_hi_hz: 50.0
    spacing: log             # the paper does not state its grid; linear: f_lo_hz, then every step_hz
    per_decade: 5            # 11 log-spaced wavelet frequencies, 0.5 ... 50 Hz
    step_hz: 1.0             # spacing linear only: 0.5, 1, 2, ... 50 Hz
    repetitions: 5           # paper: 5 per frequency
    cycles: 6.0
    min_wavelet_s: 1.0
    pause_s: 2.0             # paper: >= 2 s
    amplitude_rad: 0.1       # paper: 0.1 rad
    paper_f_q_hz: 10.0       # paper's DOB setting for dob_paper
    paper_zeta: 0.7
    design_for_plant_latency: true
    compare_predictor: true  # also run our DOB with the FSF predictor toggled (dob_on_no_predictor)
fsf_controller:
  ros__parameters:
    # Our default: the FSF on its d-step prediction (latency compensation), fed with
    # V_des = V_ff + V_c (the DOB makes the plant act like the nominal model driven by
    # V_des). compare_predictor also runs it on the measured state (dob_on_no_predictor).
    predictor.enable: true
    predictor.env_order: 2   # phi_j extrapolated at constant acceleration: with the DOB in the loop the cubic
                             # Hermite's gain peak above 20 Hz costs 4-14 points in (0.5, 50] (README)
dob:
  ros__parameters:
    enabled: true
    variant: zpet            # widest computed stable bandwidth (osl_dob_variants)
    f_q_hz: 120.0            # about half of Nyquist (225 Hz); the errors fall monotonically from 45 to 200 Hz
    zeta: 0.7
    q_dc: 0.95               # leaky Q: no integral action, so stiction cannot sustain hunting (0.95: no hunting, tested)
