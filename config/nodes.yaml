# ROS 2 parameters of the three nodes: the launch file's default parameter file, and for
#   manip-design bringup --params-file config/nodes.yaml
# Sections are keyed /**/NODE, not /manip_design/NODE: they hold in whatever namespace the nodes
# run (ros2 launch ... namespace:=cell1, manip-design bringup --namespace cell1).
# Each node declares its parameters with a type, a description and validation (on a ROS 2
# install: ros2 param describe /manip_design/trajectory rate_hz). Their defaults come from the
# packaged config/model.yaml, optimise.yaml and trajectory.yaml. The values set below are
# examples equal to those defaults; the commented lines list the other parameters with their
# defaults. (ro): read-only, set at start-up only.
#
# Precedence: a value in a node's own section beats `-p name:=value` on the command line
# (which applies to every node); a value under /** gives way to a -p that follows the file.

# Every node: the model of the arm. The model node (services solve_igm, solve_dgm, solve_idm,
# evaluate_design) has no other parameters. Keep the model the same for all three nodes, so
# that the services, the optimiser and the streamed torques describe one arm.
/**:
  ros__parameters:
    # 'report': eq. (12) as printed, reproduces Table 3; 'physical': solid cylinders.
    inertia: report
    # params_file: ''     # (ro) YAML file overriding config/model.yaml; '' = the packaged one
    # autostart: true     # (ro) configure and activate at start-up; false: wait unconfigured
    # design.l1: 0.6      # m, link 1 (L1)             [1e-6, 1e3]
    # design.l2: 0.5      # m, link 4 (L2)             [1e-6, 1e3]
    # design.l3: 0.2      # m, link 6 (L3)             [1e-6, 1e3]
    # design.l: 0.15      # m, parallelogram offset    [1e-6, 1e3]
    # design.alpha: 0.0   # rad, direction of the offset  (-pi/2, pi/2)
    # mass.r1: 0.05       # m, rods of links 1 and 4   [1e-6, 1e3]
    # mass.r2: 0.03       # m, rods of links 2 and 5   [1e-6, 1e3]
    # mass.rho: 2800.0    # kg/m^3, density            [1e-3, 1e5]
    # mass.m: 50.0        # kg, payload M              [0, 1e9]
    # mass.mmot: 30.0     # kg, motor of q2 (Mmot)     [0, 1e9]
    # workspace.x_min: -0.97   # m, the workspace rectangle LB, RU  [-1e6, 1e6]
    # workspace.y_min: 0.2
    # workspace.x_max: -0.12
    # workspace.y_max: 0.7
    # workspace.dx: 0.10625    # m, grid steps  [1e-6, 1e3]
    # workspace.dy: 0.125

# Action optimise_design, latched topic optimised_design.
/**/optimiser:
  ros__parameters:
    # The pipeline's local method after culling: 'epigraph' or 'nelder-mead' (Algorithm 3).
    local_method: epigraph
    # feedback_rate_hz: 10.0   # (ro) Hz, action feedback while a goal runs  [0.1, 100]
    # max_grid_designs: 3000000  # the largest grid a goal may search  [1, 20000000]
    # optimise_file: ''        # (ro) YAML file overriding config/optimise.yaml

# Topics joint_states and end_effector, service restart_trajectory.
/**/trajectory:
  ros__parameters:
    # Switch to each successful optimiser result from the next cycle on.
    follow_optimiser: true
    # rate_hz: 100.0           # (ro) Hz, samples and stream; default: trajectory.yaml's rate
    #                          #      [1, 1000]
    # v_max: 0.25              # (ro) m/s, speed limit along the path  [1e-6, 10]
    # a_max: 1.0               # (ro) m/s^2, acceleration limit        [1e-6, 100]
    # loop: true               # false: one cycle, then wait for restart_trajectory
    # trajectory_file: ''      # (ro) YAML file overriding config/trajectory.yaml
