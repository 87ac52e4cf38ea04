# sea_control topic contract: every topic the node suite uses, declared once.
#
# Nodes and the recorder take their topics from this file (sea_control.contract);
# nothing is hard-coded twice. Types are common_interfaces only, units SI (REP 103).
#
# Per-sample signal topics (the "signal vector" convention)
# ---------------------------------------------------------
# Every per-sample topic is a sensor_msgs/msg/JointState used as a stamped,
# self-describing vector of float64 signals:
#   header.stamp    = the sample time t_k of the plant sample k the values belong to
#                     (sim clock, integer nanoseconds: t_k = k * dt_ns with
#                     dt_ns = round(T_s * 1e9), T_s the plant_sim sample time).
#                     A controller output carries the stamp of the measurement it was
#                     computed from, so stamps identify samples end to end.
#   sequence number = k = (stamp_ns - 0) // dt_ns  (sea_control.contract.sample_index);
#                     dt_ns is also the step of /clock and is recorded as the
#                     plant_sim parameter T_s. Gaps in k are dropped messages.
#   header.frame_id = "" (unused)
#   name            = the `joints` list below (joint/actuator names, or signal names
#                     for non-joint signals)
#   position / velocity / effort = the arrays given under `fields`, element i
#                     belonging to name[i]; a field not listed is left empty.
# plant_sim subscribes to every per-sample topic of its model in lockstep mode (the
# lockstep watchdog: it names the node that went silent); dob (OSL) follows
# fsf_controller's parameter changes on /parameter_events for its stability check,
# and fsf_controller follows dob's for the same check of its own changes; each asks the
# other's standard get_parameters service once when the other was started first (its start-up
# events were missed). No other service is used between nodes.
# Where a quantity is not a joint position/velocity/effort (a voltage command, a
# disturbance estimate, an acceleration, a mass), the field used and its unit are
# stated per topic below: read the unit from here, not from the JointState docs.
version: 1

qos_profiles:
  # lockstep runs: nothing may be lost (the recorder's count must equal the publisher's).
  # keep_all: a reliable writer keeps every sample until each reader has it, so a slow
  # reader (the recorder under load) slows the run down instead of losing messages
  # (keep_last 100 lost 43-206 of 3000 at 1.5 kHz on a loaded machine); depth is unused.
  # Only from the writer's match with the reader (volatile) and while the writer lives:
  # nodes hold their first outputs until matched, the plant exits once all is acknowledged
  control:       {reliability: reliable, history: keep_all, depth: 100, durability: volatile}
  # real-time runs: the latest value is all that matters (measured: best effort depth 1
  # keeps 450 Hz through 5 processes)
  control_rt:    {reliability: best_effort, history: keep_last, depth: 1, durability: volatile}
  # real-time references, which gait_trajectory publishes one sample ahead (sample k+1 on
  # trigger k, and samples k and k+1 on the first trigger): depth 1 would let sample k+1
  # overwrite sample k before the controller took it
  control_rt_lead: {reliability: best_effort, history: keep_last, depth: 4, durability: volatile}
  # rosgraph /clock, as rclpy's TimeSource subscribes it (best effort, depth 1)
  clock:         {reliability: best_effort, history: keep_last, depth: 1, durability: volatile}
  # /diagnostics as diagnostic_updater publishes it
  diagnostics:   {reliability: reliable, history: keep_last, depth: 10, durability: volatile}
  # rcl's parameter events QoS (qos_profile_parameter_events)
  parameter_events: {reliability: reliable, history: keep_last, depth: 1000, durability: volatile}

topics:
  # ------------------------------------------------------------------ graph-wide
  - name: /clock
    type: rosgraph_msgs/msg/Clock
    qos: clock
    publisher: plant_sim
    subscribers: [state_estimator, dob, fsf_controller, impedance_controller, gait_trajectory, recorder]
    models: [osl_testbed, rfsea_linkage]
    per_sample: false
    fields:
      clock: {quantity: "simulated time t_k = k * dt_ns (published once per plant step)", unit: s}

  - name: /diagnostics
    type: diagnostic_msgs/msg/DiagnosticArray
    qos: diagnostics
    publisher: "*"
    subscribers: [recorder]
    models: [osl_testbed, rfsea_linkage]
    per_sample: false
    fields:
      status: {quantity: "one DiagnosticStatus per node: level, name = node name, message = fault summary; values: loop period/latency p50/p99/max [s], missed deadlines [-], samples [-], faults (stale_input, non_finite_input, saturation, rejected_parameter, missed_deadline, compute_error, bad_input, unstable_loop; recorder: fault.write_error) [count]", unit: "s, -"}

  - name: /parameter_events
    type: rcl_interfaces/msg/ParameterEvent
    qos: parameter_events
    publisher: "*"
    subscribers: [dob, fsf_controller, recorder]
    models: [osl_testbed, rfsea_linkage]
    per_sample: false
    fields:
      changed_parameters: {quantity: "every accepted parameter change (rclpy publishes it)", unit: "per parameter (see its descriptor)"}

  # ------------------------------------------------------------------ OSL testbed
  # sample k: plant_sim -> y_k; gait_trajectory -> references/feedforward and the
  # environment command for k; fsf_controller -> V_des = FSF (22) + feedforward;
  # dob -> V_a = V_des - V^_d; plant_sim steps with V_a and theta_j_cmd.
  - name: /osl/measurement
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: plant_sim
    subscribers: [fsf_controller, dob, gait_trajectory, recorder]
    models: [osl_testbed]
    per_sample: true
    joints: [knee_motor, environment_motor]
    fields:
      position: {symbols: [phi_a, phi_j], quantity: "y_k: sampled, quantised, noisy encoder angles, motor frame (phi = N theta, eq. (4))", unit: rad}
      velocity: {symbols: [phi_a_dot, phi_j_dot], quantity: "their measured rates, motor frame", unit: rad/s}

  - name: /osl/reference
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt_lead
    publisher: gait_trajectory
    subscribers: [fsf_controller, recorder, plant_sim]
    models: [osl_testbed]
    per_sample: true
    joints: [phi_a_des, phi_j_des, phi_a_dot_des, phi_j_dot_des, V_ff]
    fields:
      position: {symbols: [phi_a_des, phi_j_des, phi_a_dot_des, phi_j_dot_des, V_ff], quantity: "desired motor-frame state of the FSF law (22) for sample k (evaluated d samples ahead when the FSF predicts d samples); V_ff: model-inversion feedforward voltage (13)-(16) at t_k", unit: "rad, rad, rad/s, rad/s, V"}

  - name: /osl/environment_command
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: gait_trajectory
    subscribers: [plant_sim, recorder]
    models: [osl_testbed]
    per_sample: true
    joints: [environment_motor]
    fields:
      position: {symbols: [theta_j_cmd], quantity: "joint angle the position-controlled environment motor must reach at t_{k+1} (wavelets, gait + perturbation), joint frame; the plant interpolates with the secant rate", unit: rad}

  - name: /osl/voltage_desired
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: fsf_controller
    subscribers: [dob, recorder, plant_sim]
    models: [osl_testbed]
    per_sample: true
    joints: [knee_motor]
    fields:
      effort: {symbols: [V_des], quantity: "V_des = V_c (FSF (22)-(23)) + V_ff: the voltage before the DOB correction", unit: V}

  - name: /osl/motor_command
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: dob
    subscribers: [plant_sim, fsf_controller, recorder]
    models: [osl_testbed]
    per_sample: true
    joints: [knee_motor, dob]
    fields:
      effort: {symbols: [V_a, V_d_hat], quantity: "V_a = V_des - V^_d: the knee motor voltage command u_k computed from y_k, before the driver's saturation [V]; V^_d: the DOB disturbance estimate (17)-(21) [V]", unit: "V, V"}

  # ------------------------------------------------------------------ RFSEA linkage
  # sample k, as sea_control.experiments.rfsea_loop.RFSEALoop.step: plant_sim -> y_k;
  # gait_trajectory -> theta_r and the gates; state_estimator -> Kalman (20)-(22) +
  # mass estimate (24)-(30); impedance_controller -> F_d = arm PID + gravity FF (31)
  # on theta_d = theta_r + Delta theta (11)-(13), (32)-(33); dob -> tau_m (8)-(10).
  # Topics whose `joints` are signal names (not joints) carry all values in
  # `position`, each in the unit listed (the "named vector" case of the header).
  - name: /rfsea/measurement
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: plant_sim
    subscribers: [state_estimator, dob, gait_trajectory, recorder]
    models: [rfsea_linkage]
    per_sample: true
    joints: [motor, spring]
    fields:
      position: {symbols: [theta_m, x_s], quantity: "theta_m: motor encoder angle, homed at theta = 0 [rad]; x_s: spring deflection from the spring encoder [m]", unit: "rad, m"}
      effort: {symbols: [tau_m, F_s], quantity: "tau_m: motor torque in effect over [t_k, t_{k+1}) after the limits [N m]; F_s: spring force on the load, -K_s x_s (driver calibration) [N]", unit: "N m, N"}

  - name: /rfsea/reference
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt_lead
    publisher: gait_trajectory
    subscribers: [state_estimator, impedance_controller, recorder, plant_sim]
    models: [rfsea_linkage]
    per_sample: true
    joints: [theta_r, theta_r_dot, theta_r_ddot, estimation_window, impedance_window]
    fields:
      position: {symbols: [theta_r, theta_r_dot, theta_r_ddot, estimation_window, impedance_window], quantity: "reference arm angle theta_r of (11)-(13), its rate and acceleration; estimation_window: 1 inside +-0.3 s of a lowest point or the initial move, else 0; impedance_window: 1 inside +-0.3 s of a lowest point, else 0", unit: "rad, rad/s, rad/s^2, -, -"}

  - name: /rfsea/state_estimate
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: state_estimator
    subscribers: [impedance_controller, recorder, plant_sim]
    models: [rfsea_linkage]
    per_sample: true
    joints: [theta, theta_dot, theta_ddot, tau_L, m_hat, estimation_active, theta_m_ddot, x_s_ddot]
    fields:
      position: {symbols: [theta_hat, theta_dot_hat, theta_ddot_hat, tau_L_hat, m_hat, estimation_active, theta_m_ddot_hat, x_s_ddot_hat], quantity: "arm angle, rate, acceleration from the Kalman estimates (20)-(22) through the linkage (14)-(19); arm torque tau_L (2), (14); load mass m_hat (24)-(30); estimation_active: 1 if the mass estimator used sample k (window and excitation check); motor and spring accelerations", unit: "rad, rad/s, rad/s^2, N m, kg, -, rad/s^2, m/s^2"}

  - name: /rfsea/force_command
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: impedance_controller
    subscribers: [dob, recorder, plant_sim]
    models: [rfsea_linkage]
    per_sample: true
    joints: [F_d, F_pid, F_ff, theta_d, delta_theta, tau_imp]
    fields:
      position: {symbols: [F_d, F_pid, F_ff, theta_d, delta_theta, tau_imp], quantity: "F_d = F_pid + F_ff: desired load-side force; arm PID force; gravity feedforward (31); theta_d = theta_r + Delta theta (13); Delta theta (11)-(12); tau fed to the impedance model after (32)-(33)", unit: "N, N, N, rad, rad, N m"}

  - name: /rfsea/motor_command
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: dob
    subscribers: [plant_sim, recorder]
    models: [rfsea_linkage]
    per_sample: true
    joints: [motor, force_dob]
    fields:
      effort: {symbols: [tau_m_cmd, d_hat], quantity: "tau_m_cmd: motor torque command u_k of the force loop (P + FF + DOB (8)-(10)), before the driver's limits [N m]; d_hat: the force DOB's disturbance estimate [N]", unit: "N m, N"}
