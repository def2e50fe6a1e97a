"""Registers the project's model package with Drake parsers.

Every ``Parser`` in the project is made (or configured) here, so that
``package://push_servo/...`` resolves to ``models/`` and nothing is ever
fetched from the network.
"""

from pathlib import Path

from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from push_servo import resources


def models_dir() -> Path:
    """Returns the folder that holds ``package.xml`` and our models (package
    data, see :mod:`push_servo.resources`)."""
    path = resources.models_dir()
    if not (path / "package.xml").is_file():
        raise FileNotFoundError(f"push_servo models not found at {path}")
    return path


def ConfigureParser(parser: Parser) -> None:
    """Adds the ``push_servo`` package to ``parser``'s package map."""
    package_map = parser.package_map()
    if not package_map.Contains("push_servo"):
        package_map.AddPackageXml(str(models_dir() / "package.xml"))


def MakeParser(*, plant: MultibodyPlant, prefix: str = "") -> Parser:
    """Returns a ``Parser`` for ``plant`` that knows our model package.

    Args:
        plant: the plant that receives the parsed models.
        prefix: optional model-instance name prefix (scoped names).
    """
    parser = Parser(plant, prefix) if prefix else Parser(plant)
    ConfigureParser(parser)
    return parser
