import os

from setuptools import find_packages, setup

PACKAGE = 'rfid_eval'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},
    zip_safe=True,
    maintainer='RFID approach maintainers',
    maintainer_email='maintainers@rfid-approach.dev',
    description='Headless evaluation of the RFID approach: evaluator, benchmarks, report.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'evaluate = rfid_eval.evaluate:main',
            'plot_run = rfid_eval.plot_tool:main',
        ],
    },
)
