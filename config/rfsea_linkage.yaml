# RFSEA + linkage arm (paper 000, Kim & Lee, IEEE Access 2019).
# /** : the NOMINAL model every section uses (Table 1) and the linkage geometry.
#       The geometry is NOT in the paper: l1, l2, r, alpha_0, J_a, L_min, L_max
#       are plausible values of our choice (docs/readme/rfsea_plant_kalman_force.md).
# plant_sim: the TRUE plant = nominal x (1 + mismatch.*) plus unmodelled effects.
/**:
  ros__parameters:
    nominal:
      J_m: 0.62e-5        # kg m^2, Table 1
      B_m: 2.14e-4        # N m s/rad, Table 1
      M_s: 1.6            # kg, Table 1 (spring part)
      B_s: 200.0          # N s/m, Table 1
      K_s: 166712.0       # N/m, Table 1 (2 x 83.4 N/mm)
      N_m: 9425.0         # rad/m, Table 1: theta_m / x of (2)
      B_l: 170.0          # N s/m, Table 1 (load part)
      T_s: 0.001          # s: 1 kHz controller rate (not printed in the paper)
    geometry:
      l1: 0.20            # m, arm pivot -> actuator frame pivot
      l2: 0.05            # m, arm pivot -> rod end
      r: 0.20             # m, arm pivot -> load centre of mass
      alpha_0: -1.5707963267948966   # rad, theta = phi + alpha_0 (frame pivot above arm pivot)
      J_a: 0.02           # kg m^2, arm inertia without load
      L_min: 0.16         # m, actuator closed length
      L_max: 0.245        # m, actuator extended length
plant_sim:
  ros__parameters:
    mismatch:             # true = nominal x (1 + mismatch)
      K_s: 0.02
      J_m: 0.04
      B_m: -0.05
      M_s: 0.05
      B_s: 0.10
      B_l: 0.10
      k_tau: -0.03        # motor torque constant / drive gain
      J_a: 0.05
      r: 0.01
      l2: 0.005
    load:
      times: [0.0]        # s: load-mass events
      masses: [0.0]       # kg (Table 1: 0 / 2.5 / 5.0 / 7.5)
      disc_radius: 0.05   # m
    com:
      dr: 0.01            # m, radial centre-of-mass offset
      beta: 0.03          # rad, angular centre-of-mass offset
    effects:
      spring_side_mass: true
      screw_friction: true
      com_offset: true
      motor_friction: true
      quantisation: true
      noise: true
    friction:
      tau_c_motor: 1.0e-4   # N m (calibrated with the screw friction to Fig. 4's 0.8 N P-only bias)
      F_c_screw: 1.05       # N
      mu_screw: 0.03
      static_ratio: 1.2
    spring_encoder:
      counts_per_rev: 20000              # 5000 lines, interpolated (Section II)
      m_per_rev: 0.0053817361              # one rev spans 897.2 N / K_s = 5.38 mm
      noise_counts: 0.3
    motor_encoder:
      counts_per_rev: 4096
      noise_counts: 0.0
    F_max: 897.2          # N (Section II)
    tau_m_max: 0.12       # N m
    stop_ratio: 1.1
    latency_samples: 1
    substeps: 10
    arm_locked: false
    theta_0: 0.0
    init_hold: true
