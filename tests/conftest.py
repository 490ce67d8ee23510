"""Shared fixtures: a fresh virtual channel per test, the codec, data files, ready-made runs."""

from __future__ import annotations

import uuid
from pathlib import Path

import can
import pytest

from dbc.codec import get_codec

DATA = Path(__file__).parent / "data"


@pytest.fixture
def data_dir() -> Path:
    """``tests/data``."""
    return DATA


@pytest.fixture
def channel() -> str:
    """A virtual-bus channel name nobody else uses."""
    return f"test-{uuid.uuid4().hex[:12]}"


@pytest.fixture
def bus_pair(channel):
    """Two connections to one fresh virtual channel; shut down afterwards."""
    a = can.Bus(interface="virtual", channel=channel)
    b = can.Bus(interface="virtual", channel=channel)
    yield a, b
    a.shutdown()
    b.shutdown()


@pytest.fixture(scope="session")
def codec():
    """The contract's codec."""
    return get_codec()


@pytest.fixture(scope="session")
def sea_run(tmp_path_factory):
    """One 5 s lockstep SEA rise-fir run with the default configuration (shared, read-only)."""
    from tools import session
    from tools.runconfig import resolve

    out = tmp_path_factory.mktemp("sea-rise-fir")
    return session.run(resolve(None, {"plant": "sea", "law": "rise-fir", "duration_s": 5.0}), out)
