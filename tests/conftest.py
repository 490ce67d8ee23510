"""Shared fixtures: a fresh virtual channel per test, the codec, data files, ready-made runs, and the
SocketCAN plumbing (the ``socketcan`` marker's skip, the ``vcan`` and ``can_utils`` fixtures;
docs/socketcan.md)."""

from __future__ import annotations

import os
import shutil
import uuid
from pathlib import Path

import can
import pytest

from canrig.dbc.codec import get_codec
from canrig.tools.bus.specs import socketcan_unavailable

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
    from canrig.tools.run import session
    from canrig.tools.run.config import resolve

    out = tmp_path_factory.mktemp("sea-rise-fir")
    return session.run(resolve(None, {"plant": "sea", "law": "rise-fir", "duration_s": 5.0}), out)


# -- SocketCAN -------------------------------------------------------------------------------------
#: Set by `make test-socketcan` inside its VM: there a SocketCAN test that cannot run is a failure.
IN_VM = os.environ.get("CANRIG_VM") == "1"
SETUP_HINT = (
    "run `make test-socketcan` (these tests in a VM), or on Linux with vcan: sudo modprobe vcan; "
    "sudo ip link add dev {ch} type vcan; sudo ip link set up {ch}"
)


def socketcan_skip_reason(channel: str = "vcan0") -> str | None:
    """Why the SocketCAN tests cannot use *channel* here, with how to run them, or ``None``."""
    why = socketcan_unavailable(channel)
    return None if why is None else f"SocketCAN: {why}; {SETUP_HINT.format(ch=channel)}"


#: Where SocketCAN tests live: the VM collects only these files (collecting the whole suite under
#: software emulation costs minutes), so a ``socketcan`` test anywhere else is an error.
SOCKETCAN_FILES = "test_socketcan_*.py"


# -- wall-clock tests ------------------------------------------------------------------------------
#: The tests that run on the wall clock (a real-time loop against time.perf_counter, or processes
#: racing on a bus: tests/hil.py's bench): marked ``realtime`` here, by file (``None``: every test of
#: the file) or by test function, so that `make test` runs them one at a time after the others, which
#: run in parallel (pytest-xdist). Lockstep runs with processes wait on events, not on time: they
#: stay with the parallel ones. A name here that matches no test is an error (a renamed test must not
#: silently leave the serial run).
REALTIME: dict[str, tuple[str, ...] | None] = {
    "test_hardware_path.py": None,
    "test_hil_repeat.py": ("test_repeat_runs_one_after_another_against_one_rig",),
    "test_kill.py": None,
    "test_replay_hil.py": None,
    "test_replay_realtime.py": None,
    "test_replaycheck.py": ("test_one_run_replays_unchanged_and_diverges_changed",),
    "test_stall_blame.py": None,
    "test_monitor.py": ("test_monitor_against_a_real_time_run_over_the_remote_bus",),
    "test_packaging.py": ("test_realtime_run_with_rig_process_from_a_folder_with_its_own_packages",),
    "test_profiles.py": ("test_both_profiles_in_real_time",),
    "test_replay.py": ("test_a_short_real_time_run_replays_identical",),
    "test_replay_endings.py": ("test_in_real_time_the_replay_checks_for_dead_children_where_the_run_did",),
    "test_replay_bringup.py": (
        "test_a_rig_none_start_up_with_its_bring_up_replays",
        "test_the_cia402_profile_replays_and_decodes_in_its_own_layout",
    ),
    "test_replay_interrupt.py": (
        "test_an_interrupt_at_every_kind_of_safe_point_replays_identical",
        "test_an_interrupted_trace_diverges_at_the_right_frame_with_a_gain_change",
        "test_a_real_sigint_to_a_real_time_run_replays_identical",
    ),
    "test_rig_replay.py": ("test_a_real_time_run_replays_identical_on_the_rig_side",),
    "test_topologies.py": (
        "test_realtime_cross_process_run_completes_and_reports",
        "test_realtime_without_misses_matches_lockstep",
        "test_sigint_to_a_real_time_run_leaves_no_child_and_a_readable_trace",
    ),
}


def pytest_ignore_collect(collection_path, config):
    """``-m realtime`` alone (`make test`'s serial part) collects only the files :data:`REALTIME`
    names: the other files hold no wall-clock test, and importing them costs seconds."""
    name = collection_path.name
    if config.getoption("markexpr") == "realtime" and name.startswith("test_") and name.endswith(".py"):
        return True if name not in REALTIME else None
    return None


def _mark_realtime(items) -> None:
    modules = {}
    for item in items:
        names = REALTIME.get(item.path.name, ())
        if names is None or getattr(item, "originalname", item.name) in names:
            item.add_marker(pytest.mark.realtime)
        if getattr(item, "module", None) is not None:
            modules.setdefault(item.path.name, item.module)
    unknown = sorted(f"{f}::{n}" for f, mod in modules.items() for n in (REALTIME.get(f) or ()) if not hasattr(mod, n))
    if unknown:
        raise pytest.UsageError(f"tests/conftest.py REALTIME names tests that do not exist: {', '.join(unknown)}")


def pytest_collection_modifyitems(config, items):
    """Tests that use the ``vcan`` fixture are ``socketcan`` tests; ``socketcan`` tests skip (fail
    in the VM) where vcan0 cannot be opened, and must live in :data:`SOCKETCAN_FILES`. The wall-clock
    tests (:data:`REALTIME`) are marked ``realtime``."""
    _mark_realtime(items)
    reason = None
    misplaced = []
    for item in items:
        if "vcan" in getattr(item, "fixturenames", ()) and item.get_closest_marker("socketcan") is None:
            item.add_marker(pytest.mark.socketcan)
        if item.get_closest_marker("socketcan") is not None and not item.path.match(SOCKETCAN_FILES):
            misplaced.append(item.nodeid)
        if item.get_closest_marker("socketcan") is not None and not IN_VM:
            reason = reason or socketcan_skip_reason("vcan0") or ""
            if reason:
                item.add_marker(pytest.mark.skip(reason=reason))
    if misplaced:
        raise pytest.UsageError(
            f"SocketCAN tests must live in tests/{SOCKETCAN_FILES} (the files `make test-socketcan` runs in "
            f"its VM): {', '.join(misplaced)}"
        )


@pytest.fixture
def vcan(request) -> str:
    """A SocketCAN channel with a vcan interface up: ``vcan0``, or another one by indirect
    parametrisation (``@pytest.mark.parametrize("vcan", ["vcan1"], indirect=True)``). The test
    skips where it cannot be opened (fails inside `make test-socketcan`'s VM)."""
    channel = getattr(request, "param", "vcan0")
    reason = socketcan_skip_reason(channel)
    if reason:
        if IN_VM:
            pytest.fail(reason)
        pytest.skip(reason)
    return channel


@pytest.fixture
def can_utils() -> dict[str, str]:
    """Paths of can-utils' ``candump`` and ``cansend`` (skips where they are not installed)."""
    tools = {name: shutil.which(name) for name in ("candump", "cansend")}
    missing = [n for n, p in tools.items() if p is None]
    if missing:
        msg = f"can-utils not installed ({', '.join(missing)} missing): apt-get install can-utils"
        if IN_VM:
            pytest.fail(msg)
        pytest.skip(msg)
    return {n: str(p) for n, p in tools.items()}
