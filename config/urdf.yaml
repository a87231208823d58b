# Ratings of the two actuators, written into the <limit> elements of the generated URDF
# (manip-design urdf, the trajectory node's robot_description). The report gives no data on
# the drives: these are placeholders with room above the demo path's needs (peak |tau1|
# 555 N m, |tau2| 311 N m, joint rates up to 0.58 rad/s for the nominal design; the design
# criterion's worst-case torque bound is 749 N m). Set them to the real drives' ratings.
# The passive joints get the rate limits implied by the actuators' (eq. 37) and effort 0.
effort: [1000.0, 1000.0]   # N m, q1 and q2
velocity: [1.0, 1.0]       # rad/s, q1 and q2
