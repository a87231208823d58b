# A five-bar linkage over the pallet loader's workspace: two legs from base joints A1, A2,
# each a proximal link a_i driven at the base and a distal link b_i, meeting at the end
# effector P. Both motors sit on the base.
name: five-bar
description: >-
  Five-bar: proximal links a1, a2 driven at A1, A2 on the base, distal links b1, b2 meeting
  at P; elbows out, P above the elbows.
parameters:
  - {name: a1, unit: m, nominal: 0.5, interval: [0.01, 5.0], meaning: proximal link of leg 1, grid: {step: 0.04, count: 11}}
  - {name: b1, unit: m, nominal: 0.7, interval: [0.01, 5.0], meaning: distal link of leg 1, grid: {step: 0.04, count: 11}}
  - {name: a2, unit: m, nominal: 0.5, interval: [0.01, 5.0], meaning: proximal link of leg 2, grid: {step: 0.04, count: 11}}
  - {name: b2, unit: m, nominal: 0.7, interval: [0.01, 5.0], meaning: distal link of leg 2, grid: {step: 0.04, count: 11}}
  - {name: d, unit: m, nominal: 0.2, interval: [0.0, 5.0], meaning: distance A1 A2 of the base joints}
constants:
  r1: 0.05     # proximal links' radius (m)
  r2: 0.03     # distal links' radius (m)
  rho: 2800.0  # density (kg/m^3)
  M: 50.0      # payload, a point mass at P (kg)
gravity: 9.81
chains:
  # q1, q2: the proximal links' absolute angles from +x0; t1, t2: the distal links' angles
  # relative to them, so the distal links' absolute angles are theta_i = q_i + t_i.
  - name: leg1
    base: {x: -0.545 - d/2, y: -0.2}
    joints:
      - {name: q1, active: true, length: a1}
      - {name: t1, length: b1}
  - name: leg2
    base: {x: -0.545 + d/2, y: -0.2}
    joints:
      - {name: q2, active: true, length: a2}
      - {name: t2, length: b2}
cuts:
  # The distal links meet at P: |P - B_i| = b_i for both legs.
  - {name: P, between: [{joint: t1}, {joint: t2}]}
end_effector: {joint: t1, point: [0, 0]}
points:
  A1: {joint: q1, point: [-a1, 0]}
  A2: {joint: q2, point: [-a2, 0]}
  B1: {joint: q1}
  B2: {joint: q2}
  P: {joint: t1}
masses:
  - {name: proximal 1, joint: q1, type: cylinder, from: [-a1, 0], to: [0, 0], radius: r1, density: rho}
  - {name: distal 1, joint: t1, type: cylinder, from: [-b1, 0], to: [0, 0], radius: r2, density: rho}
  - {name: proximal 2, joint: q2, type: cylinder, from: [-a2, 0], to: [0, 0], radius: r1, density: rho}
  - {name: distal 2, joint: t2, type: cylinder, from: [-b2, 0], to: [0, 0], radius: r2, density: rho}
  - {name: payload, joint: t1, type: point, at: [0, 0], mass: M}
modes:
  # Working mode, elbows out: B1 left of the directed line A1 -> P, B2 right of A2 -> P.
  - {name: B1 left of A1->P, expr: (P_x - A1_x)*(B1_y - A1_y) - (P_y - A1_y)*(B1_x - A1_x), sign: positive}
  - {name: B2 right of A2->P, expr: (P_x - A2_x)*(B2_y - A2_y) - (P_y - A2_y)*(B2_x - A2_x), sign: negative}
  # Assembly mode: P left of the directed line B1 -> B2.
  - {name: P left of B1->B2, expr: (B2_x - B1_x)*(P_y - B1_y) - (B2_y - B1_y)*(P_x - B1_x), sign: positive}
criterion:
  a_nom: 1.0
  gamma_min: 0.2617993877991494   # 15 deg
  margins:
    # The angle at P between the distal links, theta1 - theta2.
    - {name: distal links at P (K2), expr: abs(sin(q1 + t1 - q2 - t2)) - sin(gamma_min), weight: 1.0e+8}
    # Each elbow's angle between its distal and proximal link, theta_i - q_i = t_i.
    - {name: elbows (K3), expr: 'min(abs(sin(t1)), abs(sin(t2))) - sin(gamma_min)', weight: 1.0e+8}
workspace:
  lower_left: [-0.97, 0.2]
  upper_right: [-0.12, 0.7]
  step: [0.10625, 0.125]
reference: {q1: 2.6919, t1: -2.0256, q2: 0.4497, t2: 2.0256}
solver: {steps: 3, iterations_per_step: 2, polish_iterations: 5}
joint_colours: {q1: '#1f77b4', q2: '#ff7f0e'}
