"""Several git revisions of ``push_servo`` in one process, for benchmarks
that compare them in interleaved blocks (a noisy machine then weighs on
all alike).

    controller_class = load_revision("HEAD~2").AdaptiveVisualTorqueController

``load_revision`` extracts ``push_servo``, ``models`` and ``diagrams`` of a
revision (``git archive``) into a temporary directory, imports the
package from there and returns the module asked for; it then drops every
``push_servo`` module from ``sys.modules``, so the next revision (or the
working tree) imports afresh. The classes and functions already loaded
keep their own module globals, so each revision runs its own code.
"""

from __future__ import annotations

import importlib
import io
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent
_TEMPORARY: list[tempfile.TemporaryDirectory] = []


def _drop_push_servo() -> None:
    for name in list(sys.modules):
        if name == "push_servo" or name.startswith("push_servo."):
            del sys.modules[name]


def load_revision(
    revision: str | None,
    module: str = "push_servo.control.adaptive_controller",
):
    """Returns ``module`` as of git ``revision`` (None: the working tree,
    i.e. whatever ``import`` finds)."""
    _drop_push_servo()
    if revision is None:
        loaded = importlib.import_module(module)
        _drop_push_servo()
        return loaded
    directory = tempfile.TemporaryDirectory(prefix="push_servo_rev_")
    _TEMPORARY.append(directory)
    extract_package(revision, Path(directory.name))
    sys.path.insert(0, directory.name)
    try:
        loaded = importlib.import_module(module)
    finally:
        sys.path.remove(directory.name)
        _drop_push_servo()
    return loaded


def short_name(revision: str | None) -> str:
    """The revision's abbreviated hash and subject (or "working tree")."""
    if revision is None:
        return "working tree"
    return subprocess.run(
        ["git", "log", "-1", "--format=%h %s", revision],
        cwd=_ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()


def extract_package(revision: str, target: Path) -> None:
    """Writes the package of ``revision`` (``push_servo``, ``models``,
    ``diagrams``, from ``git archive``) into the directory ``target``."""
    archive = subprocess.run(
        ["git", "archive", revision, "push_servo", "models", "diagrams"],
        cwd=_ROOT,
        check=True,
        capture_output=True,
    ).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(target, filter="tar")
