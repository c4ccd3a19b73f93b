"""ament_python setup of acm_estimator."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'acm_estimator'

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
        'Sensorless firing-harmonic estimator: crank decoding from CAS/CAM, firing-order '
        'amplitude and phase, gain map, in-situ calibration from the coil inductance.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'estimator=acm_estimator.node:main',
        ],
    },
)
