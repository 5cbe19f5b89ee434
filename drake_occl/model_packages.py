"""Where the project's models live, and how Drake finds them.

The folder ``models/`` is installed as the Python package ``drake_occl_models``
and registered in Drake's package map under the same name, so that
``package://drake_occl_models/industrial_arm.sdf`` resolves wherever drake-occl is
installed, editable or not.
"""

from pathlib import Path

import drake_occl_models
from pydrake.multibody.parsing import PackageMap

from drake_occl.errors import InputError
from drake_occl.yaml_files import first_line

PACKAGE_NAME = "drake_occl_models"


def models_dir() -> Path:
    """The folder that holds the project's SDF models and their package.xml."""
    return Path(drake_occl_models.__file__).resolve().parent


def add_model_packages(package_map):
    """Registers ``drake_occl_models`` in a Drake ``PackageMap`` (idempotent)."""
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(models_dir()))


def model_file_url(url, folder, source, field) -> str:
    """The URL Drake parses for a user's ``file:`` entry, checked to exist.

    ``url``: ``package://...``, ``file:///...`` or a path relative to ``folder``
    (which becomes ``file://`` plus the absolute path). Raises InputError naming
    ``source`` and ``field`` when the package is unknown or the file is missing.
    """
    if "://" not in url:
        url = "file://" + str((Path(folder) / url).resolve())
    if url.startswith("file://"):
        local = Path(url[len("file://"):])
    else:
        package_map = PackageMap()
        add_model_packages(package_map)
        try:
            local = Path(package_map.ResolveUrl(url))
        except Exception as error:  # Drake's RuntimeError for an unknown package
            raise InputError(source, field, first_line(error)) from None
    if not local.is_file():
        raise InputError(source, field, f"no such model file '{local}'")
    return url
