"""Install stewart_control as an ament_python package."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'stewart_control'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='stewart developers',
    maintainer_email='dev@stewart.local',
    description='Controller node: feedforward from the inverse model plus PID on leg lengths.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller = stewart_control.controller_node:main',
        ],
    },
)
