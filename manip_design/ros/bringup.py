"""Bringing the nodes up: all three in one process (`manip-design bringup`).

`run` runs the model, optimiser and trajectory nodes in one process and one
MultiThreadedExecutor, in one namespace, until Ctrl-C or SIGTERM (runtime.run_nodes: one
suite per namespace, a clean stop). On a ROS 2 install the launch file
launch/manip_design.launch.py starts the same nodes as three processes, with the same
namespace, parameter file and arguments.
"""

from . import model_node, optimiser_node, trajectory_node
from .runtime import run_nodes

DEFAULT_NAMESPACE = 'manip_design'
MODULES = (model_node, optimiser_node, trajectory_node)
NODES = (model_node.ModelNode, optimiser_node.OptimiserNode, trajectory_node.TrajectoryNode)
NODE_NAMES = tuple(module.NODE_NAME for module in MODULES)
PROGRAM = 'manip-design bringup'


def run(params_file=None, ros_args=(), namespace=DEFAULT_NAMESPACE, autostart=True,
        mechanism=None):
    """Run the three nodes in this process until Ctrl-C or SIGTERM; return the exit code.

    Parameters
    ----------
    params_file : str, optional
        ROS parameter file for the nodes (config/nodes.yaml is an example).
    ros_args : sequence of str
        More ROS arguments (what follows --ros-args).
    namespace : str
        The nodes' namespace, absolute or relative to /.
    autostart : bool
        False: the nodes wait unconfigured for their lifecycle transitions (lifecycle.py).
    mechanism : str, optional
        The mechanism the nodes serve (a shipped name or a file); None: the file's or the
        default, the pallet loader.

    Returns
    -------
    int
        0 after a requested stop, 2 if the nodes could not start.
    """
    return run_nodes(NODES, ros_arguments(params_file, ros_args, namespace, autostart,
                                          mechanism), NODE_NAMES)


def ros_arguments(params_file=None, ros_args=(), namespace=DEFAULT_NAMESPACE, autostart=True,
                  mechanism=None):
    """Return the argument list for rclpy.init: the program name, then the ROS arguments.

    The order is launch_ros's: the namespace remap, the file, autostart and the mechanism,
    then `ros_args`, so that a -p of `ros_args` overrides the file's /** entries.
    """
    extra = ['-r', f'__ns:={absolute_namespace(namespace)}']
    extra += ['--params-file', str(params_file)] if params_file else []
    extra += [] if autostart else ['-p', 'autostart:=false']
    extra += ['-p', f'mechanism:={mechanism}'] if mechanism else []
    return [PROGRAM, '--ros-args'] + extra + list(ros_args)


def absolute_namespace(namespace):
    """Return `namespace` with one leading slash ('manip_design' -> '/manip_design')."""
    return '/' + namespace.strip('/')
