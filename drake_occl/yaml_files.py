"""Loading user YAML files into dataclasses with errors a user can act on.

Drake's ``yaml_load_typed`` does the loading. When it fails, its message rarely
says where: :func:`load_typed` then walks the document's YAML nodes along the
schema, loading each value alone in its place, and names the innermost field
that fails (``workspace.voxel_size``, ``scenarios[1].random.seed``), its line,
and what kind of value the schema expects there.
"""

import dataclasses
import re
import types
import typing
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from drake_occl.errors import InputError

_MAP = "tag:yaml.org,2002:map"
_SEQ = "tag:yaml.org,2002:seq"


def load_typed(path, schema, defaults=None, prepare=None):
    """Loads the YAML file ``path`` into the dataclass ``schema`` (Drake's loader).

    ``defaults``: an instance of ``schema`` the file's keys are loaded over
    (Drake merges dataclasses and mappings key by key and replaces lists).
    Syntax errors (a tab indenting a key, say) name the line; an empty file, a
    document that is no mapping, unknown keys and values of the wrong kind raise
    InputError naming the file, the field and its line.
    ``prepare``: a function of the YAML text that returns the text to load (see
    :func:`load_typed_data`).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, None, "no such file")
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        raise InputError(path, None, "is not a UTF-8 text file") from None
    return load_typed_data(text, schema, path, defaults, prepare)


def load_typed_data(text, schema, source, defaults=None, prepare=None):
    """Loads the YAML text ``text`` like :func:`load_typed`; ``source`` names it in errors.

    ``prepare(text)`` rewrites the text first, keeping its lines (for what Drake's
    loader cannot tell apart alone); text it cannot parse is loaded as it is, for
    the loader's error.
    """
    if prepare is not None:
        try:
            text = prepare(text)
        except Exception:  # malformed YAML: Drake's loader says what is wrong below
            pass
    try:
        root = yaml.compose(text)
    except yaml.YAMLError as error:
        raise InputError(source, None, _syntax_message(error)) from None
    keys = ", ".join(_fields(schema))
    if root is None:
        raise InputError(source, None, f"is empty: expected a mapping with the keys {keys}")
    if root.tag != _MAP:
        raise InputError(source, None, f"expected a mapping with the keys {keys}, got "
                         f"{_describe(root)} (line {root.start_mark.line + 1})")
    try:
        return yaml_load_typed(schema=schema, data=text, defaults=defaults)
    except Exception as error:  # Drake raises RuntimeError, ValueError, TypeError, ...
        field, node, expected, leaf_error = _locate(
            root, schema, None, lambda n: _load_error(schema, n), error)
        message = expected or _leaf_message(leaf_error, node)
        raise InputError(source, field, f"{message} (line {node.start_mark.line + 1})") from None


def first_line(error):
    """The first line of an exception's message (Drake's can run long)."""
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def one_line(error):
    """An exception's whole message on one line (Drake's explanations included)."""
    text = " ".join(line.strip() for line in str(error).strip().splitlines() if line.strip())
    return text or type(error).__name__


def _syntax_message(error):
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or first_line(error)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    if "'\\t'" in problem:
        problem = "a tab character; YAML indents with spaces only"
    return f"{where}{problem}"


def _fields(schema):
    """{name: type} of a dataclass or of a Drake schema class (``__fields__``)."""
    if dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        return {f.name: hints[f.name] for f in dataclasses.fields(schema)}
    return {f.name: f.type for f in getattr(schema, "__fields__", ())}


def _load_error(schema, node):
    """What loading the document of ``node`` into ``schema`` raises (None if it loads)."""
    try:
        yaml_load_typed(schema=schema, data=yaml.serialize(node))
    except Exception as error:
        return error
    return None


def _describe(node):
    if node.tag == _MAP:
        return "a mapping"
    if node.tag == _SEQ:
        return "a list"
    if node.tag == "tag:yaml.org,2002:null" or node.value == "":
        return "nothing"
    return f"'{node.value}'"


# Drake's words for a value of the wrong type, and ours for what it expected.
_DRAKE_TYPE_ERROR = re.compile(r"Expected a <class '(\w+)'> value")
_KINDS = {"float": "a number", "int": "a whole number", "str": "a text", "bool": "true or false"}


def _alternatives(hint):
    """The types a hint allows, None left out (Optional values may be null)."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return [a for a in typing.get_args(hint) if a is not type(None)]
    return [hint]


def _locate(node, hint, field, probe, error):
    """(field, node, message or None, error) of the innermost value that fails to load.

    ``probe(n)``: what loading node ``n`` in this value's place raises (with the
    rest of the document left out), None if it loads; ``error``: what this
    value raised. The message is set where the node's kind is not the one the
    schema expects.
    """
    kinds = _alternatives(hint)
    if len(kinds) != 1:
        return field, node, None, error
    hint = kinds[0]
    origin = typing.get_origin(hint)
    fields = _fields(hint) if isinstance(hint, type) else {}
    if fields:
        if node.tag != _MAP:
            return field, node, (f"expected a mapping with the keys {', '.join(fields)}, got "
                                 f"{_describe(node)}"), error
        for key, value in node.value:
            def probe_key(n, key=key):
                return probe(yaml.MappingNode(_MAP, [(key, n)]))
            failed = probe_key(value)
            if failed is None:
                continue
            sub = f"{field}.{key.value}" if field else key.value
            if key.value not in fields:
                return sub, key, f"unknown key (expected one of {', '.join(fields)})", failed
            return _locate(value, fields[key.value], sub, probe_key, failed)
    elif origin is list:
        if node.tag != _SEQ:
            return field, node, f"expected a list, got {_describe(node)}", error
        for i, item in enumerate(node.value):
            def probe_item(n):
                return probe(yaml.SequenceNode(_SEQ, [n]))
            failed = probe_item(item)
            if failed is not None:
                return _locate(item, typing.get_args(hint)[0], f"{field}[{i}]", probe_item,
                               failed)
    elif origin is dict:
        if node.tag != _MAP:
            return (field, node, f"expected a mapping of names to values, got {_describe(node)}",
                    error)
        for key, value in node.value:
            def probe_entry(n, key=key):
                return probe(yaml.MappingNode(_MAP, [(key, n)]))
            failed = probe_entry(value)
            if failed is not None:
                return _locate(value, typing.get_args(hint)[1], f"{field}.{key.value}",
                               probe_entry, failed)
    elif hint in (int, float) and node.tag in (_MAP, _SEQ):
        return field, node, f"expected a number, got {_describe(node)}", error
    return field, node, None, error


def _leaf_message(error, node):
    message = first_line(error)
    expected = _DRAKE_TYPE_ERROR.match(message)
    if expected and expected.group(1) in _KINDS:
        return f"expected {_KINDS[expected.group(1)]}, got {_describe(node)}"
    if ("incompatible function arguments" in message and isinstance(node, yaml.ScalarNode)
            and re.fullmatch(r"[-+]?\d+", node.value)):  # a C++ int of Drake (CameraConfig)
        return f"expected a whole number of at most 2,147,483,647, got {int(node.value):,}"
    if isinstance(error, ValueError) and isinstance(node, yaml.ScalarNode):
        if "int()" in message:
            return f"expected a whole number, got '{node.value}'"
        if "float" in message:
            return f"expected a number, got '{node.value}'"
    return message
