"""Shared fixtures: the command-line binary the package is compared with."""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


def dexmap_bin() -> pathlib.Path:
    """The `dexmap` binary built from this checkout (DEXMAP_BIN overrides it)."""
    env = os.environ.get("DEXMAP_BIN")
    return pathlib.Path(env) if env else REPO / "target" / "release" / "dexmap"


@pytest.fixture(scope="session")
def cli():
    """Runs the CLI with arguments; returns its standard output (fails on a non-zero exit)."""
    binary = dexmap_bin()
    if not binary.exists():
        pytest.fail(f"{binary} is missing: build it with `cargo build --release` first")

    def run(*args, cwd=None):
        done = subprocess.run(
            [str(binary), "--quiet", *map(str, args)],
            capture_output=True,
            text=True,
            cwd=cwd,
        )
        assert done.returncode == 0, f"dexmap {' '.join(map(str, args))}: {done.stderr}"
        return done.stdout

    return run


def in_ci() -> bool:
    return os.environ.get("CI") in ("true", "1")
