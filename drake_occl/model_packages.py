"""Where the project's models live, and how Drake finds them.

The folder ``models/`` is installed as the Python package ``drake_occl_models``
and registered in Drake's package map under the same name, so that
``package://drake_occl_models/industrial_arm.sdf`` resolves wherever drake-occl is
installed, editable or not.
"""

from pathlib import Path

import drake_occl_models

PACKAGE_NAME = "drake_occl_models"


def models_dir() -> Path:
    """The folder that holds the project's SDF models and their package.xml."""
    return Path(drake_occl_models.__file__).resolve().parent


def add_model_packages(package_map):
    """Registers ``drake_occl_models`` in a Drake ``PackageMap`` (idempotent)."""
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(models_dir()))
