"""Loading user YAML files into dataclasses with errors a user can act on."""

import re
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed

from drake_occl.errors import InputError


def load_typed(path, schema, defaults=None):
    """Loads the YAML file ``path`` into the dataclass ``schema`` (Drake's loader).

    ``defaults``: an instance of ``schema`` the file's keys are loaded over
    (Drake merges dataclasses and mappings key by key and replaces lists).
    Unknown keys and mistyped values raise InputError with the file and the
    top-level field that failed.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, None, "no such file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise InputError(path, None, "is not a UTF-8 text file") from None
    return load_typed_data(text, schema, path, defaults)


def load_typed_data(text, schema, source, defaults=None):
    """Loads the YAML text ``text`` like :func:`load_typed`; ``source`` names it in errors."""
    try:
        return yaml_load_typed(schema=schema, data=text, defaults=defaults)
    except Exception as error:  # Drake raises RuntimeError, ValueError, TypeError.
        raise InputError(source, _failing_top_level_key(text, schema), first_line(error)) from None


def first_line(error):
    """The first line of an exception's message (Drake's can run long)."""
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def _failing_top_level_key(text, schema):
    """Which top-level key of a YAML document fails to load alone (None if unknown).

    Drake's loader does not always say where a bad value sits; loading each
    top-level block on its own finds the field to name.
    """
    for block in re.split(r"(?m)^(?=[A-Za-z_][\w-]*\s*:)", text):
        match = re.match(r"([A-Za-z_][\w-]*)\s*:", block)
        if not match:
            continue
        try:
            yaml_load_typed(schema=schema, data=block)
        except Exception:
            return match.group(1)
    return None
