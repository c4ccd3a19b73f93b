"""ament_python setup of acm_bringup: launch files and viewer layouts, no Python package."""

from glob import glob

from setuptools import setup

package_name = 'acm_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=[],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
        ('share/' + package_name + '/layouts', glob('layouts/*')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},  # colcon test runs pytest (pytest.ini)
    zip_safe=True,
    maintainer='ACM maintainers',
    maintainer_email='acm-maintainers@example.org',
    description=(
        'Launch files of the ACM graph (the idle closed loop on sim time, the vehicle-bag '
        'replay, two mounts, the nodes for a standard bag player) and viewer layouts '
        '(Foxglove, PlotJuggler).'
    ),
    license='Apache-2.0',
)
