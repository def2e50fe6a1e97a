"""Loads typed configuration from YAML, with command-line overrides.

A configuration is a ``dataclasses.dataclass`` read with Drake's
``yaml_load_typed``. Overrides given as ``key=value`` strings (dotted keys
for nested fields) are applied as a second YAML layer on top of the file,
so that they obey the same schema and the same type checks.
"""

import dataclasses
from pathlib import Path
from typing import TypeVar

import yaml
from pydrake.common.yaml import yaml_load_typed

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration problem that is reported to the user in one line."""


def split_override(item: str) -> tuple[str, str]:
    """``"a.b=1"`` -> ``("a.b", "1")``; ConfigError if malformed (not of the
    form key=value, an empty key part, or a value that is not YAML)."""
    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key or not all(p.strip() for p in key.split(".")):
        raise ConfigError(f"override {item!r} is not of the form key=value")
    value = value.strip()
    try:
        yaml.safe_load(f"v: {value}")
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or type(e).__name__
        raise ConfigError(
            f"{key}: {value!r} is not a valid YAML value ({problem})"
        ) from None
    return key, value


def overrides_to_yaml(overrides: list[str]) -> str:
    """Turns ``["a.b=1", "c=[1, 2]"]`` into a nested YAML document."""
    tree: dict = {}
    for item in overrides:
        key, value = split_override(item)
        node = tree
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {item!r} conflicts with another")
        if isinstance(node.get(parts[-1]), dict):
            raise ConfigError(f"override {item!r} conflicts with another")
        node[parts[-1]] = value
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

    Each override is its own layer, so that an error names its key.

    Raises:
        ConfigError: a missing file, bad YAML, an unknown key or a value of
            the wrong type, with a one-line message that names it.
    """
    source = "scenario"
    if filename is not None:
        path = Path(filename)
        if not path.is_file():
            raise ConfigError(f"scenario file not found: {path}")
        try:
            data = path.read_text()
        except (OSError, UnicodeDecodeError) as e:
            raise ConfigError(f"{path}: cannot be read ({e})") from None
        source = str(path)
    config = schema()
    layers = [(source, data or "")]
    if overrides:
        overrides_to_yaml(overrides)  # Checks the form of all of them.
        layers += [
            (split_override(item)[0], overrides_to_yaml([item]))
            for item in overrides
        ]
    for name, layer in layers:
        if not layer.strip():
            continue
        try:
            config = yaml_load_typed(data=layer, defaults=config)
        except yaml.YAMLError as e:
            mark = getattr(e, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark is not None else ""
            problem = getattr(e, "problem", None) or type(e).__name__
            raise ConfigError(
                f"{name}: not valid YAML{where} ({problem})"
            ) from None
        except Exception as e:  # Drake's typed loader: one line.
            message = _first_line(e)
            if isinstance(e, AssertionError | KeyError | IndexError):
                message = (
                    f"the value does not fit the schema's type ({message})"
                )
            if name != "scenario":
                message = f"{name}: {message}"
            raise ConfigError(message) from None
    return config


def _first_line(error: Exception) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def replace(config: T, **changes) -> T:
    """``dataclasses.replace``, re-exported for scripts."""
    return dataclasses.replace(config, **changes)
