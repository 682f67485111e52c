"""catkin's view of the flykites Python package (the pip build uses pyproject.toml)."""

import os

from setuptools import find_packages, setup

from catkin_pkg.python_setup import generate_distutils_setup

# catkin may run this file from another directory: locate src/ next to it.
_SRC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "src")

setup(**generate_distutils_setup(
    packages=["flykites"] + [p for p in find_packages(_SRC) if p != "flykites"],
    package_dir={"": "src"},
))
