"""ament_python setup of acm_tools."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'acm_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['data/*.yaml', 'data/*.csv']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ACM maintainers',
    maintainer_email='acm-maintainers@example.org',
    description=(
        'Bag recording and replay (rosbag2 layout, MCAP storage), reports and benchmarks '
        'for the ACM graph.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'acm-bench=acm_tools.bench:main',
            'acm-gain-map=acm_tools.gain_map_tool:main',
            'acm-demo=acm_tools.demo:main',
            'acm-sample-bags=acm_tools.sample_bags:main',
            'record = acm_tools.bag.record_node:main',
            'replay = acm_tools.bag.replay_node:main',
            'acm-report = acm_tools.bag.report:main',
            'bag-repair = acm_tools.bag.record_node:repair_main',
        ],
    },
)
