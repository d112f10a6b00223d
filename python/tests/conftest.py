"""Fixtures of the gaitopt package tests: the repository, the `gait` binary to compare with, temp dirs."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def gait_bin() -> Path:
    """The `gait` command line the package must agree with: $GAIT, else target/release/gait."""
    p = Path(os.environ.get("GAIT", REPO / "target" / "release" / "gait"))
    if not p.is_file():
        pytest.fail(f"{p}: no gait binary to compare with (build it: cargo build --release --bin gait)")
    return p


def run_gait(gait_bin: Path, args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(gait_bin), *map(str, args)], cwd=cwd, capture_output=True, text=True)


@pytest.fixture(scope="session")
def mujoco_available() -> bool:
    """Whether MuJoCo's library is installed (gait validate needs it)."""
    dirs = ["/usr/lib/x86_64-linux-gnu", "/usr/lib", "/usr/local/lib"]
    found = any(any(Path(d).glob("libmujoco.so*")) for d in dirs)
    if not found and os.environ.get("GAITOPT_REQUIRE_MUJOCO") == "1":
        pytest.fail("MuJoCo is required (GAITOPT_REQUIRE_MUJOCO=1) but libmujoco.so is not installed")
    return found


@pytest.fixture()
def outside(tmp_path: Path, monkeypatch) -> Path:
    """A working directory outside the repository (the package must not need it)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def copytree(src: Path, dst: Path) -> None:
    shutil.copytree(src, dst)
