"""The wheel carries the models and scenario files and works outside the
source tree (issue 15)."""

import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

import push_servo

REPO = Path(push_servo.__file__).resolve().parents[1]


def _run(args, **kwargs):
    return subprocess.run(
        args, capture_output=True, text=True, timeout=600, **kwargs
    )


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    if not (REPO / "pyproject.toml").is_file():
        pytest.skip("needs the source tree")
    # Built from a copy, so that setuptools' build/ stays out of the tree.
    src = tmp_path_factory.mktemp("src") / "push_servo_src"
    shutil.copytree(
        REPO,
        src,
        symlinks=True,
        ignore=shutil.ignore_patterns(
            ".git", "build", "out", "*.egg-info", "__pycache__", ".*_cache"
        ),
    )
    out = tmp_path_factory.mktemp("wheel")
    result = _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--disable-pip-version-check",
            "-w",
            str(out),
            str(src),
        ]
    )
    assert result.returncode == 0, result.stderr
    (path,) = out.glob("push_servo-*.whl")
    return path


def test_wheel_ships_models_and_scenarios(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for rel in ("models/package.xml", "models/iiwa14/iiwa14.sdf"):
        assert f"push_servo/_{rel}" in names, sorted(names)
    shipped = {n for n in names if n.startswith("push_servo/_diagrams/")}
    on_disk = {
        f"push_servo/_diagrams/{p.name}" for p in (REPO / "diagrams").iterdir()
    }
    assert shipped == on_disk
    models = {n for n in names if n.startswith("push_servo/_models/")}
    assert models == {
        "push_servo/_models/" + str(p.relative_to(REPO / "models"))
        for p in (REPO / "models").rglob("*")
        if p.is_file()
    }


def test_scene_runs_from_the_wheel_outside_the_source_tree(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=False)
    python = env_dir / "bin" / "python"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    # The system pip (seen through --system-site-packages) installs into
    # the venv it runs in.
    result = _run(
        [
            str(python),
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-index",
            "--disable-pip-version-check",
            str(wheel),
        ],
        env=env,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    work = tmp_path / "empty"
    work.mkdir()
    where = _run(
        [str(python), "-c", "import push_servo; print(push_servo.__file__)"],
        cwd=work,
        env=env,
    )
    assert where.returncode == 0, where.stderr
    assert Path(where.stdout.strip()).is_relative_to(env_dir), where.stdout
    result = _run(
        [
            str(env_dir / "bin" / "push-servo"),
            "scene",
            "--duration",
            "0.2",
            "--snapshot",
            "snap",
        ],
        cwd=work,
        env=env,
    )
    assert result.returncode == 0, result.stderr
    for name in ("left.png", "right.png", "diagram.dot"):
        assert (work / "snap" / name).stat().st_size > 0, name
