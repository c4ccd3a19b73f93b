"""ament_python setup of acm_graph."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'acm_graph'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},  # PEP 561: the package has types
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.xml')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},  # colcon test runs pytest (pytest.ini)
    zip_safe=True,
    maintainer='ACM maintainers',
    maintainer_email='acm-maintainers@example.org',
    description=(
        'What every node of the ACM graph needs: the sim-time block protocol, QoS and '
        'topic names, node main, settings-to-parameters, diagnostics, message arrays.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
