"""Shared fixtures: the repository root, and the `excite` command line the package is
checked against (the binary of the same tree: $EXCITE_BIN, else
$CARGO_TARGET_DIR/release/excite, else target/release/excite)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def _binary() -> Path:
    if os.environ.get("EXCITE_BIN"):
        return Path(os.environ["EXCITE_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "excite"


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def cli():
    """Run the command line in the repository root; its stdout (a failure is an error)."""
    exe = _binary()
    if not exe.is_file():
        pytest.fail(f"the excite binary is not built: {exe} (cargo build --release, or set EXCITE_BIN)")

    def run(*args: str) -> str:
        p = subprocess.run([str(exe), *args], cwd=REPO, capture_output=True, text=True)
        if p.returncode != 0:
            raise AssertionError(f"excite {' '.join(args)} exited {p.returncode}: {p.stderr}")
        return p.stdout

    return run


@pytest.fixture(scope="session")
def cli_error():
    """Run the command line expecting it to fail: (exit status, stderr)."""
    exe = _binary()

    def run(*args: str) -> tuple[int, str]:
        p = subprocess.run([str(exe), *args], cwd=REPO, capture_output=True, text=True)
        assert p.returncode != 0, f"excite {' '.join(args)} succeeded"
        return p.returncode, p.stderr

    return run


@pytest.fixture(scope="session")
def paper(repo):
    import excite

    return excite.Study(repo / "designs" / "paper.toml")
