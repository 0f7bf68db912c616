from setuptools import find_packages, setup

package_name = 'pusupu_bag_transport'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pusupu developers',
    maintainer_email='dev@pusupu.invalid',
    description='Bag transport nodes: the recorder node that writes the graph to MCAP and the player that replays a bag onto a graph.',
    license='Apache-2.0',
    # colcon test runs pytest only for a package that names it as a test dependency.
    extras_require={'test': ['pytest']},
    # Console scripts land in lib/<package> (setup.cfg), where `ros2 run` looks.
    entry_points={
        'console_scripts': [
            'recorder_node = pusupu_bag_transport.recorder_node:main',
        ],
    },
)
