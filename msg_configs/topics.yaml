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
# Where a quantity is not a joint position/velocity/effort (a voltage command, a
# disturbance estimate, an acceleration, a mass), the field used and its unit are
# stated per topic below: read the unit from here, not from the JointState docs.
version: 1

qos_profiles:
  # lockstep runs: nothing may be lost (the recorder's count must equal the publisher's)
  control:       {reliability: reliable, history: keep_last, depth: 100, durability: volatile}
  # real-time runs: the latest value is all that matters (measured: best effort depth 1
  # keeps 450 Hz through 5 processes)
  control_rt:    {reliability: best_effort, history: keep_last, depth: 1, durability: volatile}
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
      status: {quantity: "one DiagnosticStatus per node: level, name = node name, message = fault summary; values: loop period/latency p50/p99/max [s], missed deadlines [-], samples [-], faults (stale_input, non_finite_input, saturation, rejected_parameter) [count]", unit: "s, -"}

  - name: /parameter_events
    type: rcl_interfaces/msg/ParameterEvent
    qos: parameter_events
    publisher: "*"
    subscribers: [recorder]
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
    qos_realtime: control_rt
    publisher: gait_trajectory
    subscribers: [fsf_controller, recorder]
    models: [osl_testbed]
    per_sample: true
    joints: [knee_motor, environment_motor]
    fields:
      position: {symbols: [phi_a_des, phi_j_des], quantity: "desired motor-frame angles of the FSF law (22) for sample k", unit: rad}
      velocity: {symbols: [phi_a_dot_des, phi_j_dot_des], quantity: "their desired rates", unit: rad/s}
      effort: {symbols: [V_ff], quantity: "model-inversion feedforward voltage (13)-(16) on the knee motor (one element: knee_motor)", unit: V}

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
    subscribers: [dob, recorder]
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
  - name: /rfsea/measurement
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: plant_sim
    subscribers: [state_estimator, dob, impedance_controller, gait_trajectory, recorder]
    models: [rfsea_linkage]
    per_sample: true
    joints: [motor, spring]
    fields:
      position: {symbols: [theta_m, x_s], quantity: "theta_m: motor encoder angle [rad]; x_s: spring deflection from the spring encoder [m]", unit: "rad, m"}

  - name: /rfsea/state_estimate
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: state_estimator
    subscribers: [dob, impedance_controller, recorder]
    models: [rfsea_linkage]
    per_sample: true
    joints: [motor, spring, arm, load]
    fields:
      position: {symbols: [theta_m_hat, x_s_hat, phi_hat, m_hat], quantity: "Kalman estimates (20)-(22) of theta_m [rad] and x_s [m]; arm angle phi(x_l) [rad]; estimated load mass m_hat (24)-(30) [kg]", unit: "rad, m, rad, kg"}
      velocity: {symbols: [theta_m_dot_hat, x_s_dot_hat, phi_dot_hat, J_a_hat], quantity: "rates [rad/s, m/s, rad/s]; J_a_hat: estimated arm inertia from RLS [kg m^2]", unit: "rad/s, m/s, rad/s, kg m^2"}
      effort: {symbols: [theta_m_ddot_hat, x_s_ddot_hat, phi_ddot_hat, gate], quantity: "accelerations [rad/s^2, m/s^2, rad/s^2]; gate: 1 if the mass estimator updated at sample k else 0", unit: "rad/s^2, m/s^2, rad/s^2, -"}

  - name: /rfsea/reference
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: gait_trajectory
    subscribers: [impedance_controller, recorder]
    models: [rfsea_linkage]
    per_sample: true
    joints: [arm]
    fields:
      position: {symbols: [theta_r], quantity: "reference arm angle theta_r of the impedance model (11)-(13)", unit: rad}
      velocity: {symbols: [theta_r_dot], quantity: "its rate", unit: rad/s}

  - name: /rfsea/force_command
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: impedance_controller
    subscribers: [dob, recorder]
    models: [rfsea_linkage]
    per_sample: true
    joints: [spring]
    fields:
      effort: {symbols: [F_des], quantity: "desired spring force from the impedance loop + gravity feedforward (31)-(33)", unit: N}

  - name: /rfsea/motor_command
    type: sensor_msgs/msg/JointState
    qos: control
    qos_realtime: control_rt
    publisher: dob
    subscribers: [plant_sim, recorder]
    models: [rfsea_linkage]
    per_sample: true
    joints: [motor]
    fields:
      effort: {symbols: [u_m], quantity: "motor command of the force loop (PID + force DOB (9)-(10)), before the driver's limits", unit: N}
