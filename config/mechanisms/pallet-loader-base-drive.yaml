# The pallet loader's arm with its second actuator moved to the base, as palletising robots
# have it: R4 on the base turns a crank of radius c; a coupler rod of length L1, parallel to
# link 1, drives a lever of length c on link 4 behind the elbow, so the base motor sets link
# 4's absolute angle (q4 - pi) and no motor rides on link 1. The levelling parallelogram of
# links 2, 3, 5 is the pallet loader's. Links 1-6 keep the pallet loader's masses (eq. 12 as
# printed) without Mmot; crank, coupler and lever are solid cylinders of radius r2.
name: pallet-loader-base-drive
description: >-
  Pallet loader with R4 on the base driving link 4 through a second parallelogram (crank c,
  coupler L1, lever c behind the elbow); no motor carried on link 1.
parameters:
  - {name: L1, unit: m, nominal: 0.6, interval: [1.0e-6, 100.0], meaning: 'link 1, base joint to elbow', grid: {step: 0.02, count: 11}}
  - {name: L2, unit: m, nominal: 0.5, interval: [1.0e-6, 100.0], meaning: 'link 4, elbow to wrist', grid: {step: 0.02, count: 11}}
  - {name: L3, unit: m, nominal: 0.2, interval: [1.0e-6, 100.0], meaning: 'link 6, wrist to the end point O3', grid: {step: 0.02, count: 11}}
  - {name: l, unit: m, nominal: 0.15, interval: [1.0e-6, 100.0], meaning: parallelogram offset}
  - {name: alpha, unit: rad, nominal: 0.0, interval: [-1.5707963267948966, 1.5707963267948966], meaning: orientation of the offset at the base, grid: {step: 0.02, count: 11}}
  - {name: c, unit: m, nominal: 0.15, interval: [1.0e-6, 100.0], meaning: 'radius of the drive crank and of the lever on link 4'}
constants:
  r1: 0.05      # radius of the rods of links 1 and 4; thickness of plate 6 (m)
  r2: 0.03      # radius of the rods of links 2 and 5; thickness of plate 3 (m)
  rho: 2800.0   # density (kg/m^3)
  M: 50.0       # payload on link 6 (kg)
derived:
  # The cut link of Chain 2 and its end correction (eq. 4).
  L: sqrt(L3**2 + l**2 - 2*L3*l*sin(alpha))
  beta: asin(l*cos(alpha)/L)
  # The masses of eq. (10) and link 1's centre of mass (eq. 11).
  m1link: pi*r1**2*L1*rho
  m2: pi*r2**2*L1*rho
  m3: 0.5*l**2*r2*rho
  m4: pi*r1**2*L2*rho
  m5: pi*r2**2*L2*rho
  m6: 0.5*L3*l*cos(alpha)*r1*rho + M
gravity: 9.81
chains:
  - name: chain1
    joints:
      - {name: q1, active: true, length: L1}
      - {name: q2, length: L2}
      - {name: q3, length: L3}
  - name: chain2
    base: {x: l*cos(alpha), y: l*sin(alpha)}
    joints:
      - {name: q1b, length: L1}
      - {name: q2b, length: sqrt(2)*l}
      - {name: q3b, length: L2}
      - {name: q4b, length: L}
  - name: drive
    joints:
      # q4: the crank's absolute angle from +x0 (link 4's absolute angle plus pi).
      - {name: q4, active: true, length: c}
      - {name: q5, length: L1}
cuts:
  # Loop 1: both chains' F3 coincide, position and angle (eq. 17).
  - name: F3
    angle: true
    between: [{joint: q3}, {joint: q4b, angle: -beta}]
  # Loop 2: the elbow O1 on the vertex of link 3, Rot(z, 3 pi/4) Trans(x, l) in F2bar (eq. 19).
  - name: O1
    between: [{joint: q1}, {joint: q2b, point: [l*cos(3*pi/4), l*sin(3*pi/4)]}]
  # The drive parallelogram: the coupler's end on the lever of link 4, c behind the elbow.
  - name: lever
    between: [{joint: q5}, {joint: q2, point: [-L2 - c, 0]}]
end_effector: {joint: q3, point: [0, 0]}
points:
  O0: {joint: q1, point: [-L1, 0]}
  E: {joint: q1b, point: [-L1, 0]}
  F: {joint: q1b}
  O1: {joint: q1}
  O2: {joint: q2}
  O3: {joint: q3}
masses:
  # Eqs. (10-12) exactly as printed (the reading that reproduces Table 3): Izz(rod) =
  # 0.5 m (r^2 + L/3); link 1 carries no motor here.
  - {name: link1, joint: q1, type: rigid, mass: m1link, at: [-L1/2, 0], izz: 0.5*m1link*(r1**2 + L1/3)}
  - {name: link2, joint: q1b, type: rigid, mass: m2, at: [-L1/2, 0], izz: 0.5*m2*(r2**2 + L1/3)}
  - {name: link3, joint: q2b, type: rigid, mass: m3, at: [-sqrt(2)/2*l, sqrt(2)/6*l], izz: 0}
  - {name: link4, joint: q2, type: rigid, mass: m4, at: [-L2/2, 0], izz: 0.5*m4*(r1**2 + L2/3)}
  - {name: link5, joint: q3b, type: rigid, mass: m5, at: [-L2/2, 0], izz: 0.5*m5*(r2**2 + L2/3)}
  - {name: link6, joint: q3, type: rigid, mass: m6, at: ['(-2*L3 + l*sin(alpha))/3', -l*cos(alpha)/3], izz: 0}
  - {name: crank, joint: q4, type: cylinder, from: [-c, 0], to: [0, 0], radius: r2, density: rho}
  - {name: coupler, joint: q5, type: cylinder, from: [-L1, 0], to: [0, 0], radius: r2, density: rho}
  - {name: lever, joint: q2, type: cylinder, from: [-L2 - c, 0], to: [-L2, 0], radius: r2, density: rho}
modes:
  # Working mode: the report's IGM branch, s2 = +sqrt(1 - c2^2).
  - {name: elbow branch q2 in (0, pi), expr: sin(q2), sign: positive}
  # Assembly mode: the parallelograms, not crossed. The base one, O0 O1 F E (F the end of
  # link 2, E its base joint), turns the same way at O0 and at F; link 5 runs along link 4.
  - name: base parallelogram not crossed
    expr: ((O1_x - O0_x)*(E_y - O0_y) - (O1_y - O0_y)*(E_x - O0_x))*((E_x - F_x)*(O1_y - F_y) - (E_y - F_y)*(O1_x - F_x))
    sign: positive
  - {name: link 5 parallel to link 4, expr: cos(q1b + q2b + q3b - q1 - q2), sign: positive}
  - {name: coupler parallel to link 1, expr: cos(q4 + q5 - q1), sign: positive}
criterion:
  a_nom: 1.0
  gamma_min: 0.2617993877991494
  margins:
    - {name: base parallelogram (P2), expr: abs(sin(q1 - alpha)) - sin(gamma_min), weight: 1.0e+8}
    - {name: elbow parallelogram (P3), expr: abs(cos(q1 + q2 - alpha)) - sin(gamma_min), weight: 1.0e+8}
    - {name: drive parallelogram, crank against link 1, expr: abs(sin(q4 - q1)) - sin(gamma_min), weight: 1.0e+8}
workspace:
  lower_left: [-0.97, 0.2]
  upper_right: [-0.12, 0.7]
  step: [0.10625, 0.125]
reference: {q1: 1.2, q2: 1.5, q3: 0.4416, q1b: 1.2, q2b: 1.1562, q3b: 0.3438, q4b: 1.0851,
           q4: -0.4416, q5: 1.6416}
solver: {steps: 4, iterations_per_step: 2, polish_iterations: 6}
joint_colours: {q1: '#1f77b4', q4: '#ff7f0e'}
