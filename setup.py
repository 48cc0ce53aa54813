"""Package list for setuptools (everything else is in pyproject.toml).

``packages.find`` cannot be combined with the ``package-dir`` mapping that ships the top-level
``shaders/`` and ``assets/`` folders as ``relightviewer._shaders`` / ``relightviewer._assets``,
so the list is computed here: every ``relightviewer*`` package plus those two.
"""

from setuptools import find_packages, setup

DATA_PACKAGES = ["relightviewer._shaders", "relightviewer._assets"]

setup(packages=find_packages(include=["relightviewer", "relightviewer.*"]) + DATA_PACKAGES)
