"""ament_python build of dlgp_cbf_ros (colcon build, or pip for the Makefile route)."""

from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'dlgp_cbf_ros'


def share_tree(directory):
    """Map every file under ``directory`` to ``share/<pkg>/<same relative path>``."""
    entries = {}
    for path in glob(os.path.join(directory, '**', '*'), recursive=True):
        if os.path.isfile(path):
            entries.setdefault(os.path.join('share', PACKAGE, os.path.dirname(path)), []).append(
                path)
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
    ] + share_tree('config') + share_tree('worlds'),
    install_requires=['setuptools'],
    # Optional engine of campaigns (--executor ray); the pin is requirements-ray.txt's.
    extras_require={'ray': ['ray==2.58.0']},
    zip_safe=True,
    maintainer='dlgp_cbf_ros maintainers',
    maintainer_email='maintainers@dlgp-cbf-ros.org',
    description='DLGP-CBF safe navigation among moving obstacles for ROS 2 Jazzy.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sim_node = dlgp_cbf_ros.nodes.sim_node:main',
            'perception_node = dlgp_cbf_ros.nodes.perception_node:main',
            'barrier_node = dlgp_cbf_ros.nodes.barrier_node:main',
            'controller_node = dlgp_cbf_ros.nodes.controller_node:main',
            'driver_node = dlgp_cbf_ros.nodes.driver_node:main',
            'launch_all = dlgp_cbf_ros.launch_all:main',
            'experiment = dlgp_cbf_ros.experiment:main',
            'campaign = dlgp_cbf_ros.campaign:main',
        ],
    },
)
