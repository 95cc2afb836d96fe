"""Install stewart_ros as an ament_python package."""
from setuptools import find_packages, setup

PACKAGE = 'stewart_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['py.typed', 'fastdds_discovery.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='stewart developers',
    maintainer_email='dev@stewart.local',
    description='The ROS contract of the stewart suite: topics, QoS, conversions, node main, '
                'parameter tables.',
    license='Apache-2.0',
)
