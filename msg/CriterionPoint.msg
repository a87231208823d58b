# The design criterion at one point X of the workspace grid (report, section 5).

float64 x           # m, end-effector point X in the base frame F0
float64 y           # m
bool reachable      # false: no IGM solution (P1), J = 0
float64 q1          # rad, actuated joint q1 at X (the report branch); 0 where unreachable
float64 q2          # rad, actuated joint q2
float64 penalty     # J_pen = K2 P2 + K3 P3, the parallelogram angle-limit penalty; inf where
                    # unreachable
float64 torque      # N m, J_obj = sigma_max(B(Qa) J_man^-1(Qa)) a_nom + ||G(Qa)||; NaN where
                    # unreachable, inf where singular
float64 criterion   # 1/(N m), J = 1 / (J_pen + J_obj)
