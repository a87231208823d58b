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
    # design.L1: 0.6      # m, link 1
    # design.L2: 0.5      # m, link 4
    # design.L3: 0.2      # m, link 6
    # design.l: 0.15      # m, parallelogram offset
    # design.alpha: 0.0   # rad, direction of the offset

# Action optimise_design, latched topic optimised_design.
/**/optimiser:
  ros__parameters:
    # The pipeline's local method after culling: 'epigraph' or 'nelder-mead' (Algorithm 3).
    local_method: epigraph
    # feedback_rate_hz: 10.0   # (ro) Hz, action feedback while a goal runs
    # optimise_file: ''        # (ro) YAML file overriding config/optimise.yaml

# Topics joint_states and end_effector, service restart_trajectory.
/**/trajectory:
  ros__parameters:
    # Switch to each successful optimiser result from the next cycle on.
    follow_optimiser: true
    # rate_hz: 100.0           # (ro) Hz, samples and stream; default: trajectory.yaml's rate
    # loop: true               # false: one cycle, then wait for restart_trajectory
    # autostart: true          # (ro) false: wait for restart_trajectory
    # trajectory_file: ''      # (ro) YAML file overriding config/trajectory.yaml
