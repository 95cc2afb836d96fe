"""Install stewart_sim as an ament_python package."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'stewart_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
        (f'share/{PACKAGE}/config/motion', glob('config/motion/*')),
        (f'share/{PACKAGE}/launch', glob('launch/*.launch.py')),
        # `stewart-sim` on PATH (colcon's setup.bash adds install/<pkg>/bin); the same entry
        # point is also installed under lib/stewart_sim for `ros2 run stewart_sim stewart-sim`.
        ('bin', ['scripts/stewart-sim']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='stewart developers',
    maintainer_email='dev@stewart.local',
    description='Plant simulator, trajectory, bag tools and the stewart-sim orchestrator.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'stewart-sim = stewart_sim.cli.main:entry',
            'interfaces_demo = stewart_sim.interfaces_demo:main',
            'plant = stewart_sim.plant.node:main',
            'trajectory = stewart_sim.trajectory.node:main',
            'recorder = stewart_sim.bags.recorder_node:main',
            'replay = stewart_sim.bags.replay_node:main',
            'analyse = stewart_sim.analysis.report:main',
            'run_end = stewart_sim.engines.run_end:main',
            'description = stewart_sim.description.node:main',
            'command = stewart_sim.command.node:main',
        ],
    },
)
