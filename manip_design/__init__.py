"""manip_design: design and analysis of a planar parallelogram arm (pallet loader)."""

from importlib import metadata

# package.xml holds the one version string; setup.py copies it into the metadata.
__version__ = metadata.version('manip_design')

# rosidl's generated modules manip_design.msg, .srv and .action may lie in another folder than
# this source (scripts/setup_ros.sh names it in site-packages/manip_design.pkg): add it here.
__path__ = __import__('pkgutil').extend_path(__path__, __name__)
