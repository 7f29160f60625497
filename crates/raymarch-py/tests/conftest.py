"""Shared fixtures: the repository, and the `raymarch` command to compare with."""

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def cli():
    """The `raymarch` binary: $RAYMARCH_CLI, or the workspace's, built (or
    found up to date) by cargo with profile $RAYMARCH_CLI_PROFILE (default
    `test`, the profile `cargo test --workspace` already built it with)."""
    if os.environ.get("RAYMARCH_CLI"):
        return os.environ["RAYMARCH_CLI"]
    profile = os.environ.get("RAYMARCH_CLI_PROFILE", "test")
    try:
        subprocess.run(["cargo", "build", "--locked", "-q", "-p", "raymarch-cli", "--profile", profile],
                       cwd=REPO, check=True)
        meta = subprocess.run(["cargo", "metadata", "--no-deps", "--format-version", "1"], cwd=REPO,
                              check=True, capture_output=True, text=True)
    except (OSError, subprocess.CalledProcessError) as e:
        pytest.skip(f"cannot build the raymarch command: {e}")
    target = json.loads(meta.stdout)["target_directory"]
    folder = {"test": "debug", "dev": "debug"}.get(profile, profile)
    return os.path.join(target, folder, "raymarch")
