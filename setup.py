"""Ship the example robots, paths and scenes inside the package (as kinsmooth.robots, kinsmooth.paths and
kinsmooth.scenes), so that a non-editable install keeps the registry and the examples; everything else is in
pyproject.toml."""

from setuptools import find_packages, setup

EXAMPLES = ["kinsmooth.robots", "kinsmooth.paths", "kinsmooth.scenes"]

setup(packages=find_packages(include=["kinsmooth*"]) + EXAMPLES,
      package_dir={"kinsmooth.robots": "robots", "kinsmooth.paths": "paths", "kinsmooth.scenes": "scenes"},
      package_data={"kinsmooth.robots": ["*.json", "*.urdf"], "kinsmooth.paths": ["*.csv"],
                    "kinsmooth.scenes": ["*.yaml"]})
