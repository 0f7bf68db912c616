from glob import glob

from setuptools import find_packages, setup

package_name = 'pusupu_bag'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['schema/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/schema', glob(package_name + '/schema/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pusupu developers',
    maintainer_email='dev@pusupu.invalid',
    description='ROS-free MCAP bag input/output: the writer, the reader and metadata, repair of a damaged bag.',
    license='Apache-2.0',
    # colcon test runs pytest only for a package that names it as a test dependency.
    extras_require={'test': ['pytest']},
    # Console scripts land in lib/<package> (setup.cfg), where `ros2 run` looks.
    entry_points={
        'console_scripts': [
        ],
    },
)
