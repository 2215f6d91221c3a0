"""Tests that need a Debian binary: skip with the package to install, or fail in CI."""

import os
import shutil

import pytest

# CI sets this so that a missing Debian binary fails the run instead of skipping its tests.
REQUIRE_BINARIES = os.environ.get("DRAKE_SLIP_REQUIRE_BINARIES", "") not in ("", "0")


def require_binary(name: str, package: str) -> str:
    """The path of an executable; skip (fail in CI) naming the Debian package when it is missing."""
    path = shutil.which(name)
    if path is None:
        message = f"`{name}` is not installed: apt-get install {package}"
        if REQUIRE_BINARIES:
            pytest.fail(message + " (DRAKE_SLIP_REQUIRE_BINARIES is set)")
        pytest.skip(message)
    return path
