"""`pip install .`: the package's Python side alone (metadata and console scripts in setup.cfg).

The ROS package, with its interfaces, executables under lib/feed_axis_sim/ and share/ files,
is built by colcon through CMakeLists.txt.
"""
from setuptools import setup

setup()
