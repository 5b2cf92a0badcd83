"""Shared fixtures: the paper scenario and a few random ones."""

import matplotlib
import pytest

matplotlib.use("Agg")

import swarm  # noqa: E402


@pytest.fixture(scope="session")
def paper():
    return swarm.load_scenario("yan2024")


@pytest.fixture(scope="session")
def paper_env(paper):
    return paper.environment
