"""Fixtures shared by the node tests (the test files themselves skip when rclpy is absent)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def ros():
    """A :class:`node_harness.RosHarness` (rclpy on localhost, own domain id) for the tests of one module."""
    from node_harness import RosHarness

    harness = RosHarness()
    yield harness
    harness.close()
    assert not harness.unexpected_errors, f"the executor thread raised: {harness.unexpected_errors[:3]}"
