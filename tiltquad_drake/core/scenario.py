"""Typed YAML loading with errors that name the field: the scenario loader's machinery.

Before ``yaml_load_typed`` runs, the raw YAML is checked against the schema so that an unknown
key, a wrong type or a missing required field gives one :class:`ConfigError` naming the full
path (``tilt.vehicle.mass_kg``) and what is allowed, instead of Drake's context-free message.
After loading, every dataclass's ``validate()`` runs, again with the path in the message. The
scenario schema itself (made of each vehicle's section) is :mod:`tiltquad_drake.vehicles`.
"""

import dataclasses
import os
import re
import types
import typing
from pathlib import Path
from typing import Any

import yaml
from pydrake.common.yaml import yaml_load_typed

from tiltquad_drake.core.errors import ConfigError

#: Largest input file read (bytes): scenario and campaign files are a few kB.
MAX_INPUT_BYTES = 1_000_000


def read_text(path: str | os.PathLike[str], what: str = "scenario file") -> str:
    """The text of a YAML input file, or a :class:`ConfigError` saying why it cannot be read:
    missing, a folder or a device, larger than :data:`MAX_INPUT_BYTES`, binary (a NUL byte), or
    not UTF-8."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{what} {str(path)!r} is a folder, not a file")
    if not path.exists():
        raise ConfigError(f"{what} {str(path)!r} does not exist")
    if not path.is_file():
        raise ConfigError(f"{what} {str(path)!r} is not a regular file")
    try:
        with path.open("rb") as handle:
            data = handle.read(MAX_INPUT_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"{what} {str(path)!r} cannot be read: {exc.strerror}") from None
    if len(data) > MAX_INPUT_BYTES:
        raise ConfigError(
            f"{what} {str(path)!r} is larger than {MAX_INPUT_BYTES} bytes: not a {what}"
        )
    if b"\0" in data:
        raise ConfigError(f"{what} {str(path)!r} is a binary file, not YAML text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: {data[exc.start]:#04x})"
        ) from None
    return text.removeprefix("\ufeff")


def parse_yaml(text: str, source: str) -> Any:
    """The YAML document in ``text``, or one :class:`ConfigError` line naming ``source``: not
    YAML, a key given twice in one mapping (at any depth), or more than one document."""
    try:
        return yaml_safe_load(text)
    except DuplicateKeyError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML ({' '.join(str(exc).split())})") from None


def load_typed(
    schema: type, text: str, source: str, *, what: str, required: tuple[str, ...] = ()
) -> tuple[dict, Any]:
    """``yaml_load_typed(schema, text, retain_map_defaults=True)`` with path-named errors.

    Returns ``(raw mapping, typed object)``; every nested ``validate()`` has run.
    """
    raw = parse_yaml(text, source)
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: the top level must be a mapping of {what} fields")
    for key in required:
        if key not in raw:
            raise ConfigError(f"{source}: missing required field '{key}'")
    _check_against_schema(raw, schema, prefix="", source=source)
    try:
        value = yaml_load_typed(schema=schema, data=text, retain_map_defaults=True)
    except (RuntimeError, ValueError, TypeError) as exc:  # the pre-check should catch these
        raise ConfigError(f"{source}: {exc}") from None
    validate_tree(value, prefix="", source=source)
    return raw, value


class DuplicateKeyError(yaml.YAMLError):
    """A mapping names one key twice (YAML's last-one-wins would hide the first)."""


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-6`` as a float, as YAML 1.2 and ``yaml_load_typed`` do
    (PyYAML's YAML 1.1 rules need a dot and a signed exponent, and give the string '1e-6'),
    and that refuses a key given twice in one mapping, at any depth."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue  # the base class reports unhashable keys
            line = key_node.start_mark.line + 1
            if key in seen:
                where = _mapping_path(self, node)
                raise DuplicateKeyError(
                    f"key '{where}{key}' is given twice (lines {seen[key]} and {line}); YAML "
                    "would keep only the last one: remove or rename one"
                )
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _mapping_path(loader: "_Loader", target: yaml.Node) -> str:
    """The dotted path (``tilt.vehicle.``) of mapping ``target`` in the loader's document."""
    root = getattr(loader, "_root_node", None)
    if root is None:
        return ""

    def walk(node: yaml.Node, prefix: str) -> str | None:
        if node is target:
            return prefix
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                name = getattr(key_node, "value", "?")
                found = walk(value_node, f"{prefix}{name}.")
                if found is not None:
                    return found
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                found = walk(item, f"{prefix.rstrip('.')}[{i}].")
                if found is not None:
                    return found
        return None

    return walk(root, "") or ""


def yaml_safe_load(text: str) -> Any:
    """``yaml.safe_load`` with the float rule of :class:`_Loader` (for scenario-like files)."""
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return None
        loader._root_node = root
        return loader.construct_document(root)
    finally:
        loader.dispose()


def _check_against_schema(raw: Any, schema: type, prefix: str, source: str) -> None:
    """Recursively check a raw YAML mapping against a dataclass schema."""
    hints = typing.get_type_hints(schema)
    names = [f.name for f in dataclasses.fields(schema)]
    for key, value in raw.items():
        where = f"{prefix}{key}"
        if key not in hints:
            raise ConfigError(f"{source}: unknown key '{where}'; allowed here: {names}")
        _check_value(value, hints[key], where, source)


def _check_value(value: Any, hint: Any, where: str, source: str) -> None:
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return
        (inner,) = [a for a in args if a is not type(None)]
        _check_value(value, inner, where, source)
        return
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f"{source}: '{where}' must be a mapping of {hint.__name__} fields")
        _check_against_schema(value, hint, prefix=f"{where}.", source=source)
        return
    if origin is list:
        if not isinstance(value, list):
            raise ConfigError(f"{source}: '{where}' must be a list, got {value!r}")
        for i, item in enumerate(value):
            _check_value(item, args[0], f"{where}[{i}]", source)
        return
    expected = {float: (int, float), int: (int,), bool: (bool,), str: (str,)}.get(hint)
    if expected is None:
        return
    bad_bool = isinstance(value, bool) and hint is not bool
    if bad_bool or not isinstance(value, expected):
        raise ConfigError(
            f"{source}: '{where}' must be of type {hint.__name__}, got {type(value).__name__} "
            f"{value!r}"
        )


def validate_tree(obj: Any, prefix: str, source: str) -> None:
    """Run ``validate()`` bottom-up on every dataclass, prefixing errors with the field path."""
    for field in dataclasses.fields(obj):
        child = getattr(obj, field.name)
        if dataclasses.is_dataclass(child):
            validate_tree(child, f"{prefix}{field.name}.", source)
    if hasattr(obj, "validate"):
        try:
            obj.validate()
        except ConfigError as exc:
            message = str(exc)
            leaf = prefix.rstrip(".").rpartition(".")[2]
            if leaf and message.startswith((f"{leaf}.", f"{leaf}[")):  # already names its part
                prefix = prefix[: -len(leaf) - 1]
            raise ConfigError(f"{source}: {prefix}{message}") from None
