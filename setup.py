"""Packaging of manip_design for pip (a virtual environment) and colcon (ament_python)."""

import glob
import re

from setuptools import find_packages, setup

PACKAGE = 'manip_design'


def _version_from_package_xml():
    # package.xml holds the one version string of the project.
    with open('package.xml', encoding='utf-8') as stream:
        return re.search(r'<version>([^<]+)</version>', stream.read()).group(1)


setup(
    name=PACKAGE,
    version=_version_from_package_xml(),
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob.glob('config/*.yaml') + glob.glob('config/*.rviz')),
        ('share/' + PACKAGE + '/config/mechanisms', glob.glob('config/mechanisms/*.yaml')),
    ],
    install_requires=['numpy', 'scipy', 'pin', 'PyYAML', 'matplotlib', 'pymoo'],
    # Brute force on a Dask cluster: pip install 'manip_design[distributed]'; the browser
    # view (manip-design view): 'manip_design[view]'.
    extras_require={'distributed': ['dask==2026.8.0', 'distributed==2026.8.0'],
                    'view': ['viser==1.1.1']},
    zip_safe=True,
    maintainer='manip_design maintainers',
    maintainer_email='maintainers@manip-design.org',
    description='Kinematics, dynamics and design optimisation of a planar parallelogram arm.',
    license='Apache-2.0',
    # The ROS 2 Jazzy wheels are built for CPython 3.11 only.
    python_requires='>=3.11',
    entry_points={
        'console_scripts': [
            'manip-design = manip_design.cli:main',
            'manip-design-model-node = manip_design.ros.model_node:main',
            'manip-design-optimiser-node = manip_design.ros.optimiser_node:main',
            'manip-design-trajectory-node = manip_design.ros.trajectory_node:main',
        ],
    },
)
