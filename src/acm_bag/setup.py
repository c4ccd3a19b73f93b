"""ament_python setup of acm_bag."""

from setuptools import find_packages, setup

package_name = 'acm_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},  # PEP 561: the package has types
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},  # colcon test runs pytest (pytest.ini)
    zip_safe=True,
    maintainer='ACM maintainers',
    maintainer_email='acm-maintainers@example.org',
    description=(
        'Bags of the ACM graph: record, replay, bag-repair and the typestore (rosbag2 '
        'layout, MCAP storage).'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'record = acm_bag.record_node:main',
            'replay = acm_bag.replay_node:main',
            'bag-repair = acm_bag.record_node:repair_main',
        ],
    },
)
