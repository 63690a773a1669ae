"""The one packaging setting pyproject.toml cannot say: qnav_core's packages as found, plus
``qnav_core.base.bundled_maps``, which pyproject.toml's ``package-dir`` maps to the root's ``maps/``
folder (so that a wheel carries the bundled maps; ``qnav_core.base.resources`` finds them)."""

from setuptools import find_packages, setup

setup(packages=[*find_packages(include=["qnav_core*"]), "qnav_core.base.bundled_maps"])
