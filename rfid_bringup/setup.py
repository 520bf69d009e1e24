from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'rfid_bringup'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'),
         glob('config/*.yaml') + glob('config/*.json') + glob('config/*.rviz')),
        (os.path.join('share', PACKAGE, 'launch'), glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='RFID approach maintainers',
    maintainer_email='maintainers@rfid-approach.dev',
    description='Bringup of the RFID approach: system table, runner, launch files, tools.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'approach_monitor = rfid_bringup.approach_monitor:main',
            'bag_recorder = rfid_bringup.bag_recorder:main',
        ],
    },
)
