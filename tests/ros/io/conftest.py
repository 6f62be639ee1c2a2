"""Fixtures of the ROS I/O tests: one sample bag per session."""

import pytest
from rosio_samples import SampleBag, write_sample_bag


@pytest.fixture(scope="session")
def sample_bag(tmp_path_factory) -> SampleBag:
    return write_sample_bag(tmp_path_factory.mktemp("bags") / "sample_drive")
