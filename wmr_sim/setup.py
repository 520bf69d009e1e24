from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'wmr_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'), glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='RFID approach maintainers',
    maintainer_email='maintainers@rfid-approach.dev',
    description='Simulated differential-drive base (cmd_vel in; odometry, TF, clock out).',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wmr_sim_node = wmr_sim.wmr_sim_node:main',
        ],
    },
)
