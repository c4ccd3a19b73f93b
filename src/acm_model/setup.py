"""ament_python setup of acm_model."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'acm_model'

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
        'Shared physics of the active engine mount: hydraulic mount model (Eqs. 1-11) in '
        'frequency and time domain, Maxwell actuator force law (Eq. 13), coil electrics, '
        'parameters of Tables 2 and 3.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'acm-model=acm_model.cli:main',
        ],
    },
)
