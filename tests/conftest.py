"""Shared fixtures: registry robots are loaded once per session."""

from __future__ import annotations

import pytest

from kinsmooth.registry import load_robot


@pytest.fixture(scope="session")
def robots():
    """A cache ``name -> Robot`` of registry arms."""
    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = load_robot(name)
        return cache[name]

    return get
