"""Test support: reference implementations, oracles and helpers shared by the tests."""
