"""Registers the project's model package with Drake parsers.

Every ``Parser`` in the project is made (or configured) here, so that
``package://push_servo/...`` resolves to ``models/`` and nothing is ever
fetched from the network.
"""

from pathlib import Path

from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

_MODELS_DIR = Path(__file__).resolve().parents[2] / "models"


def models_dir() -> Path:
    """Returns the folder that holds ``package.xml`` and our models."""
    if not (_MODELS_DIR / "package.xml").is_file():
        raise FileNotFoundError(
            f"push_servo models not found at {_MODELS_DIR}; install the "
            "project from its source tree with pip install -e ."
        )
    return _MODELS_DIR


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
