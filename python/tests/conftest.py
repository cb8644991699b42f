"""Shared fixtures of the pytest suite: the source tree's scenarios and the CLI (ctest sets
SKEIN_SOURCE_DIR and SKEIN_CLI; run by hand from the source tree, they default to it and build/)."""
import os
import pathlib

import pytest

SOURCE_DIR = pathlib.Path(os.environ.get("SKEIN_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
SCENARIOS = SOURCE_DIR / "scenarios"
CLI = pathlib.Path(os.environ.get("SKEIN_CLI", SOURCE_DIR / "build" / "skein"))


def pytest_configure(config):
    config.addinivalue_line("markers", "statistical: a Monte Carlo test (ctest label `statistical`)")


@pytest.fixture
def scenarios():
    return SCENARIOS


@pytest.fixture
def cli():
    return CLI
