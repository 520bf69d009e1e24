from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'rfid_motion'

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
    description='Motion executor: MotionCommand windows on any base through cmd_vel.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'motion_executor = rfid_motion.motion_executor:main',
        ],
    },
)
