"""Where the package's data is: the model package and the scenario files.

``models/`` and ``diagrams/`` stay at the top of the repository; the
package reaches them as ``push_servo/_models`` and ``push_servo/_diagrams``
(symbolic links in the source tree, copies in a wheel), found with
``importlib.resources``, so that an editable install, a wheel and a source
checkout on ``PYTHONPATH`` all resolve them the same way.
"""

from importlib.resources import files
from pathlib import Path


def _package_dir(name: str) -> Path:
    path = Path(str(files("push_servo").joinpath(name)))
    if not path.is_dir():
        raise FileNotFoundError(
            f"push_servo data folder {name} not found at {path}; reinstall "
            "push-servo (pip install push-servo, or pip install -e . from "
            "its source tree)"
        )
    return path


def models_dir() -> Path:
    """The folder of ``package.xml`` (package ``push_servo``) and models."""
    return _package_dir("_models")


def diagrams_dir() -> Path:
    """The folder of the scenario YAML files (``default.yaml``, ...)."""
    return _package_dir("_diagrams")
