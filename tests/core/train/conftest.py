"""Session fixtures of the training tests: one tiny profile file and one tiny simulated drive."""

import pytest

from tests.core.train.train_fixtures import write_tiny_extract, write_tiny_profile


@pytest.fixture(scope="session")
def tiny_profile(tmp_path_factory):
    return write_tiny_profile(tmp_path_factory.mktemp("profile"))


@pytest.fixture(scope="session")
def tiny_extract(tmp_path_factory):
    """16 frames of town seed 3 at 192x64 on the tiny grid, with bev_gt/ and pseudolabels/ (read only)."""
    return write_tiny_extract(tmp_path_factory.mktemp("drive") / "ex", seed=3, frames=16)
