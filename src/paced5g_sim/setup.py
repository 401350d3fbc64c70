from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(**generate_distutils_setup(packages=["paced5g_sim", "paced5g_sim.report"], package_dir={"": "src"}))
