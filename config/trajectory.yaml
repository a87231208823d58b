# The demo trajectory of section 6: straight segments through these points, stopping at each,
# with a trapezoidal speed profile. Positions in m in the base frame F0 (x to the side of the
# washing chambers, y up), speed in m/s, acceleration in m/s^2, sampling rate in Hz, force
# in N in F0.
#
# The report's own four points are in a figure missing from its text. These make one pallet
# cycle inside the workspace rectangle LB = [-0.97, 0.2], RU = [-0.12, 0.7]:
#   1 -> 2  lift a pallet straight up off the low station at the far end (0.35 m vertical);
#   2 -> 3  carry it level over to the chamber, reach pulled in (0.6 m horizontal);
#   3 -> 4  set it down on the chamber's rack (0.05 m vertical: shorter than v_max^2 / a_max,
#           so this segment has a triangular speed profile).
# Every point of the path is reachable and within the parallelogram angle limits for the
# nominal design and for the grid optimum.
points:
  - [-0.85, 0.25]   # 1: pick at the low station, far reach
  - [-0.85, 0.60]   # 2: lifted clear of the station
  - [-0.25, 0.60]   # 3: above the chamber's rack, reach pulled in
  - [-0.25, 0.55]   # 4: set down on the rack
v_max: 0.25   # speed limit along the path
a_max: 1.0    # tangential acceleration limit
rate: 100.0   # sampling rate of the demo (the ROS trajectory node streams at this rate)
# The force F = [Fx, Fy] the end effector exerts on its surroundings along the path (eq. 44:
# tau = B qdd + C qd + G + J_man^T F), e.g. [0.0, -200.0] to press down with 200 N; or one
# [Fx, Fy] per segment (3 for the points above), the next segment's applying where two meet.
force: [0.0, 0.0]
