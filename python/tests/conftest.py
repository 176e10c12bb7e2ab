"""Shared fixtures: the repository root (the tests run from there, as the README's commands
do) and the `twin` binary of the same build (`cargo build --release -p twin`, which
`.ci/run` runs first; `SPHERE_TWIN_BIN` overrides it)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _at_repo_root(monkeypatch):
    monkeypatch.chdir(ROOT)


@pytest.fixture(scope="session")
def twin_bin() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    path = Path(os.environ.get("SPHERE_TWIN_BIN", target / "release" / "twin"))
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo build --release -p twin` first")
    return path


def twin(twin_bin: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(twin_bin), *args], capture_output=True, text=True, cwd=ROOT)


def bundled_scenarios() -> list[Path]:
    return sorted((ROOT / "assets" / "scenarios").glob("*.toml"))
