# The kinematic design parameters of a mechanism (SI units, rad). Any mechanism's design is
# its vector xi in the order its mechanism file declares (names); the pallet loader's
# xi = [L1 L2 L3 l alpha] also has the named fields l1 .. alpha below, in lowercase like the
# nodes' parameters design.l1 .. design.alpha.
#
# Input (a request's design override, a goal's centre): mechanism '' or the node's; xi empty
# = the named fields (the pallet loader only), else exactly the mechanism's parameters, and
# names empty or equal to the declared order. A design for another mechanism than the
# node's is INVALID_DESIGN. Output: mechanism, xi and names always; the named fields too for
# the pallet loader, left at their defaults for other mechanisms.
# `ros2 param describe` shows the pallet loader's physical domain of each named field.

string<=64 mechanism       # the mechanism's name (its file's `name`); '' = the node's
float64[<=32] xi           # the design vector in the file's declared order; [] = the fields below
string<=64[<=32] names     # the names of xi (the file's parameters); [] on input = declared order

float64 l1 0.6      # m, L1: link 1, from the base joint R3 (q1) to the elbow joint R4 (q2)
float64 l2 0.5      # m, L2: link 4, from the elbow joint to the wrist O2
float64 l3 0.2      # m, L3: link 6, from the wrist O2 to the end-effector point X (O3)
float64 l 0.15      # m, parallelogram offset: Chain 2 is based at l [cos(alpha), sin(alpha)]
float64 alpha 0.0   # rad, direction of the parallelogram offset in the base frame F0
