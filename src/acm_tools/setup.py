"""ament_python setup of acm_tools."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'acm_tools'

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
        'Tools on top of the ACM graph: acm-report, acm-bench, acm-demo, acm-eol, acm-gain-map, '
        'acm-launch, acm-sample-bags and the in-process batch loop.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'acm-bench=acm_tools.bench:main',
            'acm-gain-map=acm_tools.gain_map_tool:main',
            'acm-demo=acm_tools.demo:main',
            'acm-eol=acm_tools.eol:main',
            'acm-launch=acm_tools.launch_files:main',
            'acm-sample-bags=acm_tools.sample_bags:main',
            'acm-report = acm_tools.report:main',
        ],
    },
)
