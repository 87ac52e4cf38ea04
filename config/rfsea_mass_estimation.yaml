# Experiment rfsea_mass_estimation (paper 000, Kim & Lee IEEE Access 2019,
# Section IV, Figs. 9-10): RLS vs LMS load-mass estimation and the
# mass-compensated impedance controller on the RFSEA with linkage arm.
# ROS 2 params-file layout; sections are node names. The plant, Kalman and
# force-control defaults come from their parameter tables (see
# docs/readme/rfsea_plant_kalman_force.md); `sea_experiment rfsea_mass_estimation
# --set section.param=value` overrides what is here.
impedance_controller:
  ros__parameters:
    mass_estimator.lam: 1.0              # forgetting factor; 1 inside a window (see reset policy)
    mass_estimator.reset_on_window: true # reset the mass covariance at each window start (no window trap)
    mass_estimator.P0_J: 1.0e-6          # kg^2 m^4: prior std 1e-3 = 5 % of nominal J_a; J_a is not identifiable in a window
    mass_estimator.P0_m: 1000.0          # kg^2: weak prior on m at each window start
    mass_estimator.P_max: 10000.0        # bound on trace(P): no windup
    mass_estimator.m0: 0.0               # kg
    mass_estimator.load_inertia: true    # m r^2 theta'' in the mass regressor
    gating.half_width_s: 0.3             # paper: ~0.3 s before and after each lowest point
    gating.cos_min: 0.2                  # excitation check on the gravity regressor
    impedance.K_d: 150.0                 # N m/rad
    impedance.B_d: 10.0                  # N m s/rad (not printed in the paper; our choice)
    impedance.m_ref: 0.0                 # kg: target impedance set up for no load (Section IV)
    impedance.inertia_comp: true         # also compensate Delta m r^2 theta_ref''
experiment:
  ros__parameters:
    theta_init_deg: 30.0                 # initial angle (positive down); not printed
    initial_move_s: 3.0                  # paper: 3 s to the reference angle 0 deg
    dip_deg: 40.0                        # sinusoid depth below horizontal; not printed
    period_s: 3.0                        # not printed; our choice (see docs/readme/rfsea_mass_impedance.md)
    cycles_per_load: 2                   # paper: two cycles, then stop for one
    pause_cycles: 1
    loads_increasing: [0.0, 2.5, 5.0, 7.5]
    loads_decreasing: [7.5, 5.0, 2.5, 0.0]
    initial_masses: [2.5, 5.0, 7.5]      # Fig. 9 (a)-(c)
    calibration: true
    calibration_mass_kg: 4.0             # known reference mass, not one of the test loads
    lms_paper_tau_s: 0.41                # Fig. 9: 57.77 % -> 17.18 % in 0.5 s
