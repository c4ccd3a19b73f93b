"""ament_python setup of acm_plant_sim."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'acm_plant_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.yaml', 'data/*.csv', 'py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},  # colcon test runs pytest (pytest.ini)
    zip_safe=True,
    maintainer='ACM maintainers',
    maintainer_email='acm-maintainers@example.org',
    description=(
        'Simulated engine (CAM and 60-2 CAS pulses, engine-side mount motion) and '
        'simulated ACM mount with actuator and coil amplifier, on deterministic sim time.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'engine_sim=acm_plant_sim.engine_node:main',
            'exciter_sim=acm_plant_sim.exciter_node:main',
            'mount_sim=acm_plant_sim.mount_node:main',
        ],
    },
)
