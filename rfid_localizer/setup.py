from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'rfid_localizer'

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
    description='RFID localizer: reads in, target estimates out.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'localizer_node = rfid_localizer.localizer_node:main',
            'calibrate = rfid_localizer.calibration:main',
            'guided_calibration = rfid_localizer.guided_calibration_node:main',
        ],
    },
)
