"""manip_design: design and analysis of a planar parallelogram arm (pallet loader)."""

from importlib import metadata

# package.xml holds the one version string; setup.py copies it into the metadata.
__version__ = metadata.version('manip_design')
