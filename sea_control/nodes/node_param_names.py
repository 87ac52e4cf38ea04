"""Every parameter name some sea_control node declares (any model, trajectory), for
:mod:`sea_control.nodes.known_params`. Written by ``python -m sea_control.nodes.known_params``:
do not edit; test_param_messages.py fails when a table changed and this was not written again."""
NAMES = frozenset("""
B_k F_max K_k adapter amplitude_rad arm_locked body_mass_kg calibration calibration_mass_kg
chunk_size_kib com.beta com.dr compare_predictor compression cutoff_scan_max_hz cycles
cycles_per_load dataset design_for_plant_latency diagnostics_period_s dip_deg dob.d_max
dob.delay_samples dob.enabled dob.f_c_hz dob_in_prediction drain.final_stamp_ns drain.quiet_s
drain.timeout_s driver.deadband_v effects.com_offset effects.motor_friction effects.noise
effects.quantisation effects.screw_friction effects.spring_side_mass electrical.inductance_h
enable.coulomb enable.current_limit enable.mismatch enable.noise enable.quantisation
enable.saturation enable.stiction enable.transmission_hysteresis enable.viscous enabled
encoder_resolution_deg env.bandwidth_hz env.damping_ratio env.max_accel_rad_s2 env.max_speed_rad_s
env.mode estimator executor f_hi_hz f_lo_hz f_q_hz fade_in_s flush_period_s force.K_p force.ff_gain
force.ref_filter_hz friction.F_c_screw friction.coulomb_nm friction.load_coefficient
friction.mu_screw friction.static_ratio friction.stiction_nm friction.stribeck_velocity_rad_s
friction.tau_c_motor friction.viscous_nms gating.cos_min gating.half_width_s gating.tau_min
geometry.J_a geometry.L_max geometry.L_min geometry.alpha_0 geometry.l1 geometry.l2 geometry.r
gravity_ff i_max_a impedance.B_d impedance.K_d impedance.contact_sign impedance.inertia_comp
impedance.m_ref impedance.theta_ddot_lpf_hz init_hold initial_masses initial_move_s kind
latency_samples limit_hz lms_mu_grid lms_paper_tau_s load.disc_radius load.masses load.times
loads_decreasing loads_increasing lockstep.ack_timeout_s lockstep.expect_nodes lockstep.resend_s
lockstep.settle_s lockstep.start_timeout_s lockstep.timeout_s lowpass.f_c_acc_hz lowpass.f_c_vel_hz
mass_estimator.P0_J mass_estimator.P0_m mass_estimator.P_max mass_estimator.lam
mass_estimator.lms_mu mass_estimator.lms_prior_weight mass_estimator.load_inertia mass_estimator.m0
mass_estimator.m_max mass_estimator.nlms_mu mass_estimator.reset_on_window
mass_estimator.sigma_min_sq min_wavelet_s mismatch.B_l mismatch.B_m mismatch.B_s mismatch.J
mismatch.J_a mismatch.J_m mismatch.K_s mismatch.K_t mismatch.M_s mismatch.R mismatch.b
mismatch.k_tau mismatch.l2 mismatch.r mode model motor.jerk_psd motor.noise motor.resolution
motor_encoder.counts_per_rev motor_encoder.noise_counts n_steps nlms_mu_grid noise.phi_dot_std_rad_s
noise.phi_std_rad nominal.B_l nominal.B_m nominal.B_s nominal.J nominal.J_m nominal.K_s nominal.K_t
nominal.M_s nominal.N nominal.N_m nominal.R nominal.T_s nominal.b output p2_hz paper_f_q_hz
paper_zeta pause_cycles pause_s per_decade period_s pid.K_d pid.K_i pid.K_p pid.i_max
plant_latency_samples predictor.enable predictor.env_band_hz predictor.env_filter_hz
predictor.env_model predictor.env_noise_weight predictor.env_order predictor.env_sigma_phi_dot_rad_s
predictor.env_sigma_phi_rad predictor.env_use_rate predictor.env_window predictor.offset_samples
publish_truth pulse.amplitude_deg pulse.enable pulse.every_n_strides pulse.fall_s pulse.first_stride
pulse.hold_s pulse.onset_pct pulse.rise_s pulse.shape q_dc queue_depth realtime.clock_every
realtime.sched_priority realtime.settle_s repetitions rmse_window run run_paper_configs seed
snapshot_parameters spacing spring.hp_hz spring.jerk_psd spring.model spring.noise spring.resolution
spring_encoder.counts_per_rev spring_encoder.m_per_rev spring_encoder.noise_counts stale_timeout_s
step_hz stop_ratio stride_period_s strides substeps tau_m_max tau_scale theta_0 theta_init_deg
trajectory transmission.backlash_rad transmission.breakaway_nm transmission.elements
transmission.slip_fraction transmission.stiffness_nm_rad v_supply variant velocity_filter_hz
watchdog.action watchdog.damping_v_s_per_rad watchdog.timeout_s zeta
""".split())
