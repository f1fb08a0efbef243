"""Shared pytest configuration of the test suite."""

from __future__ import annotations


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "slow: real-time or long tests (deadlines on the wall clock, big runs)"
    )
