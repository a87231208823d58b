"""Launch the model, optimiser and trajectory nodes, one process each.

    ros2 launch manip_design manip_design.launch.py [params_file:=FILE.yaml]

params_file is a ROS parameter file for the three nodes; default: the package's
config/nodes.yaml. Without ros2 launch, `manip-design bringup` runs the same nodes in one
process.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'manip_design'
# The nodes' executables: the console scripts of setup.py. Each node sets its own name and
# namespace (/manip_design/model, /manip_design/optimiser, /manip_design/trajectory).
EXECUTABLES = (
    'manip-design-model-node',
    'manip-design-optimiser-node',
    'manip-design-trajectory-node',
)


def generate_launch_description():
    """Return the launch description: the params_file argument and the three nodes."""
    default_params = os.path.join(get_package_share_directory(PACKAGE), 'config', 'nodes.yaml')
    params_file = LaunchConfiguration('params_file')
    nodes = [Node(package=PACKAGE, executable=executable, parameters=[params_file],
                  output='screen')
             for executable in EXECUTABLES]
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=default_params,
                              description='ROS parameter file for the three nodes'),
        *nodes,
    ])
