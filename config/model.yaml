# The report's model (Svejda, WP5-DV026, 2015): design, mass model and design criterion.
# Lengths in m, angles in rad, masses in kg, density in kg/m^3.
design:
  # Kinematic parameters xi = [L1 L2 L3 l alpha] (eq. 78).
  L1: 0.6       # link 1 (and its parallel link 2), base joint q1 to elbow joint q2
  L2: 0.5       # link 4 (and its parallel link 5), elbow to wrist
  L3: 0.2       # end-effector link 6, wrist to the end point O3
  l: 0.15       # parallelogram offset (legs of the triangular link 3)
  alpha: 0.0    # orientation of the parallelogram offset at the base
mass:
  # Dynamic parameters mu = [r1 r2 rho M Mmot] (eq. 79).
  r1: 0.05      # radius of the rods of links 1 and 4; thickness of plate 6
  r2: 0.03      # radius of the rods of links 2 and 5; thickness of plate 3
  rho: 2800.0   # density of every link
  M: 50.0       # payload, a point mass on link 6
  Mmot: 30.0    # the actuator of q2, carried at the elbow of link 1
  gravity: 9.81 # magnitude of gravity, acting along -y0
  # 'report': eq. (12) as printed (reproduces Table 3); 'physical': solid cylinders.
  inertia: report
criterion:
  workspace:
    lower_left: [-0.97, 0.2]
    upper_right: [-0.12, 0.7]
    step: [0.10625, 0.125]   # 9 x 5 = 45 points
  gamma_min: 0.2617993877991494   # 15 deg, the smallest parallelogram angle
  K2: 1.0e+8
  K3: 1.0e+8
  a_nom: 1.0                      # m/s^2, the end-effector acceleration bound of eq. (65)
  # The criterion family (README, "Design criteria"): torque-bound (eq. 65, the report's),
  # worst-case, static (eq. 57), effort (eq. 53), path-peak, path-rms.
  name: torque-bound
  # How the points make a design's J: min (the report's max-min), mean or rms of the cost
  # J_pen + J_obj; null: the criterion's own (rms for path-rms, min for the others).
  aggregate: null
  # F = [Fx, Fy] (N, frame F0): the force the end effector must exert at every point; it
  # adds J_man^T F to the static torques. A payload set is a list mass.M, e.g. [0, 50, 80].
  force: [0.0, 0.0]
  # Example 1 for rotary actuators, off when null: J_pen += K_q * sum_i
  # max(0, |q_i - center_i| - range_i), e.g. {center: [1.5, 1.5], range: [1.2, 1.2], K_q: 1.0e+8}
  joint_range: null
  # The task path of path-peak and path-rms, {points, v_max, a_max, rate}; what it leaves
  # out (null: everything) is config/trajectory.yaml's. It must lie inside the workspace.
  path: null
