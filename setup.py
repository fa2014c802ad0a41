"""Ship the example robots and paths inside the package (as kinsmooth.robots and kinsmooth.paths), so that
a non-editable install keeps the registry; everything else is in pyproject.toml."""

from setuptools import find_packages, setup

setup(packages=find_packages(include=["kinsmooth*"]) + ["kinsmooth.robots", "kinsmooth.paths"],
      package_dir={"kinsmooth.robots": "robots", "kinsmooth.paths": "paths"},
      package_data={"kinsmooth.robots": ["*.json", "*.urdf"], "kinsmooth.paths": ["*.csv"]})
