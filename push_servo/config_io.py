"""Loads typed configuration from YAML, with command-line overrides.

A configuration is a ``dataclasses.dataclass`` read with Drake's
``yaml_load_typed``. Overrides given as ``key=value`` strings (dotted keys
for nested fields) are applied as a second YAML layer on top of the file,
so that they obey the same schema and the same type checks.
"""

import dataclasses
from pathlib import Path
from typing import TypeVar

from pydrake.common.yaml import yaml_load_typed

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration problem that is reported to the user in one line."""


def overrides_to_yaml(overrides: list[str]) -> str:
    """Turns ``["a.b=1", "c=[1, 2]"]`` into a nested YAML document."""
    tree: dict = {}
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"override {item!r} is not of the form key=value")
        node = tree
        parts = key.strip().split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {item!r} conflicts with another")
        node[parts[-1]] = value.strip()
    return _dump(tree, indent=0)


def _dump(tree: dict, *, indent: int) -> str:
    lines = []
    pad = " " * indent
    for key, value in tree.items():
        if isinstance(value, dict):
            lines.append(f"{pad}{key}:")
            lines.append(_dump(value, indent=indent + 2))
        else:
            lines.append(f"{pad}{key}: {value}")
    return "\n".join(lines)


def load_config(
    *,
    schema: type[T],
    filename: str | Path | None = None,
    data: str | None = None,
    overrides: list[str] | None = None,
) -> T:
    """Loads ``schema`` from a YAML file (or text), then applies overrides.

    Raises:
        ConfigError: a missing file, an unknown key or a value of the wrong
            type, with a one-line message that names it.
    """
    if filename is not None:
        path = Path(filename)
        if not path.is_file():
            raise ConfigError(f"scenario file not found: {path}")
        data = path.read_text()
    config = schema()
    layers = [data or ""]
    if overrides:
        layers.append(overrides_to_yaml(overrides))
    for layer in layers:
        if not layer.strip():
            continue
        try:
            config = yaml_load_typed(data=layer, defaults=config)
        except (RuntimeError, ValueError, TypeError) as e:
            raise ConfigError(_first_line(e)) from None
    return config


def _first_line(error: Exception) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def replace(config: T, **changes) -> T:
    """``dataclasses.replace``, re-exported for scripts."""
    return dataclasses.replace(config, **changes)
