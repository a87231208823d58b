"""Launch the model, optimiser and trajectory nodes, one process each.

    ros2 launch manip_design manip_design.launch.py [namespace:=NS] [params_file:=FILE.yaml]
        [use_sim_time:=true|false] [log_level:=debug|info|warn|error|fatal]
        [autostart:=true|false] [mechanism:=NAME|FILE]

namespace: the nodes' namespace (default manip_design: /manip_design/model, ...).
params_file: a ROS parameter file for the three nodes (default: the package's
config/nodes.yaml); key its sections `/**/NODE:` so that they hold in any namespace.
autostart: true (default): each node (a managed, lifecycle node) configures and activates
itself; false: they wait unconfigured for `ros2 lifecycle set /NS/NODE configure`, then
`activate`.
mechanism: what the three nodes serve, a shipped mechanism (pallet-loader, the default;
pallet-loader-base-drive, five-bar) or the path of a mechanism file; it overrides the
parameter file's `mechanism`.
Without ros2 launch, `manip-design bringup` runs the same nodes in one process, with the
same options.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'manip_design'
# The nodes' executables, in lib/manip_design of the install prefix (ros2 run finds them
# there too). Each names its node (model, optimiser, trajectory); the namespace comes from
# here (launch_ros passes it as -r __ns:=...).
EXECUTABLES = (
    'manip-design-model-node',
    'manip-design-optimiser-node',
    'manip-design-trajectory-node',
)
LOG_LEVELS = ('debug', 'info', 'warn', 'error', 'fatal')


def generate_launch_description():
    """Return the launch description: the six arguments and the three nodes."""
    default_params = os.path.join(get_package_share_directory(PACKAGE), 'config', 'nodes.yaml')
    arguments = [
        DeclareLaunchArgument('namespace', default_value='manip_design',
                              description='namespace of the three nodes'),
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS parameter file for the three nodes'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              choices=['true', 'false'],
                              description='take time from /clock'),
        DeclareLaunchArgument('autostart', default_value='true', choices=['true', 'false'],
                              description='configure and activate the nodes at start-up'),
        DeclareLaunchArgument('log_level', default_value='info', choices=list(LOG_LEVELS),
                              description='logging level of the nodes'),
        DeclareLaunchArgument('mechanism', default_value='pallet-loader',
                              description='the mechanism served: a shipped name or a '
                                          'mechanism file'),
    ]
    nodes = [
        Node(package=PACKAGE, executable=executable,
             namespace=LaunchConfiguration('namespace'),
             # The file first: use_sim_time given here wins over one in the file.
             parameters=[LaunchConfiguration('params_file'),
                         {'use_sim_time': LaunchConfiguration('use_sim_time'),
                          'autostart': LaunchConfiguration('autostart'),
                          'mechanism': LaunchConfiguration('mechanism')}],
             ros_arguments=['--log-level', LaunchConfiguration('log_level')],
             output='screen')
        for executable in EXECUTABLES
    ]
    return LaunchDescription(arguments + nodes)
