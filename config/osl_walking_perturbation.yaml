# Experiment osl_walking_perturbation (paper 001, Sec. III-B, eqs. (34)-(37)).
# Plant/FSF/DOB defaults come from config/osl_testbed.yaml (calibrated testbed).
experiment:
  ros__parameters:
    strides: 4               # compared: stride 2 (unperturbed) and stride 3 (perturbed)
    fade_in_s: 0.6
    paper_f_q_hz: 5.0        # the paper's DOB in the walking test
    paper_zeta: 1.5
    rmse_window: stride
    design_for_plant_latency: true
gait_trajectory:
  ros__parameters:
    body_mass_kg: 80.0       # paper: 80 kg
    stride_period_s: 1.2     # paper: 1.2 s
    pulse.amplitude_deg: 5.0 # paper: 5 deg at the start of stance
    pulse.onset_pct: 0.0
fsf_controller:
  ros__parameters:
    predictor.enable: true   # as in osl_frequency_response.yaml (our default design)
    predictor.env_order: 2
dob:
  ros__parameters:
    enabled: true
    variant: zpet
    f_q_hz: 120.0            # about half of Nyquist (225 Hz); the errors fall monotonically from 45 to 200 Hz
    zeta: 0.7
    q_dc: 0.95               # leaky Q: no integral action, so stiction cannot sustain hunting (0.95: no hunting, tested)
