# Scenario of `sea_experiment rfsea_force_step` (paper 000, Fig. 4): force step to
# 5 N with the load locked, P + feedforward alone vs. P + DOB. Everything not set
# here takes the defaults of config/rfsea_linkage.yaml (same values as the tables).
/**:
  ros__parameters:
    nominal:
      J_m: 0.62e-5
      B_m: 2.14e-4
      M_s: 1.6
      B_s: 200.0
      K_s: 166712.0
      N_m: 9425.0
      B_l: 170.0
      T_s: 0.001
plant_sim:
  ros__parameters:
    arm_locked: true       # force bench test: the arm is clamped
    theta_0: 0.0
    load:
      times: [0.0]
      masses: [0.0]
dob:
  ros__parameters:
    force:
      K_p: 2.0
      ff_gain: 1.0
      ref_filter_hz: 2.0   # the "feedforward filter" of Fig. 4
    dob:
      f_c_hz: 25.0
      delay_samples: 1
force_step:
  ros__parameters:
    F_desired: 5.0
    t_step: 0.5
    duration: 4.0
    settle_window: 1.5
