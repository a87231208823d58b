# Kinematic design parameters xi = [L1 L2 L3 l alpha] of the planar arm (SI units, rad), named
# in lowercase like the nodes' parameters design.l1 .. design.alpha. The defaults are the
# report's nominal design; `ros2 param describe` shows each one's physical domain.

float64 l1 0.6      # m, L1: link 1, from the base joint R3 (q1) to the elbow joint R4 (q2)
float64 l2 0.5      # m, L2: link 4, from the elbow joint to the wrist O2
float64 l3 0.2      # m, L3: link 6, from the wrist O2 to the end-effector point X (O3)
float64 l 0.15      # m, parallelogram offset: Chain 2 is based at l [cos(alpha), sin(alpha)]
float64 alpha 0.0   # rad, direction of the parallelogram offset in the base frame F0
