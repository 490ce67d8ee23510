"""``canrig check-law``: is a law fit for replay tests? Deterministic, no wall clock, no unseeded
random numbers.

The law runs three times in lockstep against the in-process rig (a fresh instance, another fresh
instance, and the first one again after ``reset()``), each on an identical rig, and the three
traces' digests are compared. While it runs, the standard library's and numpy's clock and random
functions are watched (:class:`Watch`): a call whose stack passes through the law's module is
recorded with the law's line, so a law that reads ``time.monotonic()`` or draws
``random.random()`` is named even when its trace happens to repeat.
"""

from __future__ import annotations

import argparse
import datetime
import hashlib
import random
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType, ModuleType
from typing import Any

import can
import numpy as np

from canrig.tools.cli.common import positive_float

#: The perf clock before any patching: the loop measures the compute time with it, so that the
#: watch's own cost is not counted as the law's.
_PERF = time.perf_counter

__all__ = ["CheckReport", "Watch", "add_subparser", "check_law"]

DESCRIPTION = """\
Check that a law can be regression-tested by replay: run it three times in lockstep on the
in-process rig (a fresh instance, a second fresh instance, the first after reset()) and compare
the trace digests; meanwhile watch the wall clock (time.time, monotonic, perf_counter, ...,
datetime.now/today) and the random generators (random's global functions, random.Random() and
SystemRandom, numpy.random's global functions, default_rng()/RandomState() without a seed) for
calls made from the law's own code, and name each with the law's file and line.

SPEC is what --law takes: a registered name, FILE.py:CLASS or MODULE:CLASS. Its [controller.law]
table (and any other) comes from --config.

Exit status: 0 deterministic and clean, 1 a finding (a different digest, a clock read, an
unseeded draw, or a run that faulted), 2 bad arguments, spec or configuration.
"""


def _words(text: str) -> tuple[str, ...]:
    return tuple(text.split())


#: The watched functions: the clock (module time), random's and numpy.random's global generators.
_TIME = _words(
    "time time_ns monotonic monotonic_ns perf_counter perf_counter_ns process_time process_time_ns "
    "thread_time thread_time_ns"
)
_RANDOM = _words(
    "random uniform randint randrange choice choices shuffle sample gauss normalvariate lognormvariate "
    "expovariate vonmisesvariate gammavariate betavariate paretovariate weibullvariate triangular "
    "getrandbits randbytes"
)
_NUMPY = _words(
    "rand randn random random_sample ranf sample randint random_integers normal uniform standard_normal "
    "choice shuffle permutation exponential poisson binomial beta gamma lognormal laplace bytes"
)


@dataclass
class Watch:
    """Records clock reads and unseeded random draws made from the law's code.

    :ivar modules: module names whose frames count as the law's (set once the law is loaded).
    :ivar clock: ``"time.monotonic"`` -> {``"file:line"``: calls}.
    :ivar unseeded: ``"random.random"`` -> {``"file:line"``: calls}.
    """

    modules: set[str] = field(default_factory=set)
    clock: dict[str, Counter[str]] = field(default_factory=dict)
    unseeded: dict[str, Counter[str]] = field(default_factory=dict)
    _seeded: set[str] = field(default_factory=set)

    def law_line(self) -> str | None:
        """``file:line`` of the innermost frame of the law's modules on the stack (``None``: none)."""
        frame: FrameType | None = sys._getframe(2)
        while frame is not None:
            if frame.f_globals.get("__name__") in self.modules:
                return f"{frame.f_code.co_filename}:{frame.f_lineno}"
            frame = frame.f_back
        return None

    def _note(self, table: dict[str, Counter[str]], name: str) -> None:
        where = self.law_line()
        if where is not None:
            table.setdefault(name, Counter())[where] += 1

    def clock_fn(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def watched(*args: Any, **kwargs: Any) -> Any:
            self._note(self.clock, name)
            return fn(*args, **kwargs)

        return watched

    def draw_fn(self, name: str, fn: Callable[..., Any], family: str) -> Callable[..., Any]:
        def watched(*args: Any, **kwargs: Any) -> Any:
            if family not in self._seeded:
                self._note(self.unseeded, name)
            return fn(*args, **kwargs)

        return watched

    def seed_fn(self, name: str, fn: Callable[..., Any], family: str) -> Callable[..., Any]:
        def watched(*args: Any, **kwargs: Any) -> Any:
            if self.law_line() is not None:
                if args and args[0] is not None:
                    self._seeded.add(family)  # the law seeds the global generator: its draws repeat
                else:
                    self._note(self.unseeded, name)
            return fn(*args, **kwargs)

        return watched

    def constructor(self, name: str, cls: type, seed_arg: int | None) -> type:
        """A subclass of *cls* that records an instance made by the law without a seed."""
        watch = self

        def __init__(obj: Any, *args: Any, **kwargs: Any) -> None:
            seed = None if seed_arg is None else (args[seed_arg] if len(args) > seed_arg else kwargs.get("seed"))
            if seed is None:
                where = watch.law_line()
                if where is not None:
                    watch.unseeded.setdefault(name, Counter())[where] += 1
            base_init(obj, *args, **kwargs)

        base_init: Callable[..., None] = cls.__init__  # type: ignore[misc]  # the base's, called unbound
        return type(cls.__name__, (cls,), {"__init__": __init__, "__module__": cls.__module__})


@contextmanager
def watching(watch: Watch) -> Iterator[Watch]:
    """Patch the clock and random functions for the duration (restored after)."""
    saved: list[tuple[ModuleType | type, str, Any]] = []

    def patch(owner: Any, name: str, new: Any) -> None:
        saved.append((owner, name, getattr(owner, name)))
        setattr(owner, name, new)

    for name in _TIME:
        if hasattr(time, name):
            patch(time, name, watch.clock_fn(f"time.{name}", getattr(time, name)))
    stamp = watch.clock_fn
    base_dt, base_date = datetime.datetime, datetime.date
    dt_cls = type(
        "datetime",
        (base_dt,),
        {
            "now": classmethod(lambda c, tz=None: stamp("datetime.now", base_dt.now)(tz)),
            "utcnow": classmethod(lambda c: stamp("datetime.utcnow", base_dt.utcnow)()),
            "today": classmethod(lambda c: stamp("datetime.today", base_dt.today)()),
        },
    )
    date_cls = type("date", (base_date,), {"today": classmethod(lambda c: stamp("date.today", base_date.today)())})
    patch(datetime, "datetime", dt_cls)
    patch(datetime, "date", date_cls)
    for name in _RANDOM:
        if hasattr(random, name):
            patch(random, name, watch.draw_fn(f"random.{name}", getattr(random, name), "random"))
    patch(random, "seed", watch.seed_fn("random.seed()", random.seed, "random"))
    patch(random, "Random", watch.constructor("random.Random()", random.Random, 0))
    patch(random, "SystemRandom", watch.constructor("random.SystemRandom()", random.SystemRandom, None))
    npr = np.random
    for name in _NUMPY:
        if hasattr(npr, name):
            patch(npr, name, watch.draw_fn(f"numpy.random.{name}", getattr(npr, name), "numpy"))
    patch(npr, "seed", watch.seed_fn("numpy.random.seed()", npr.seed, "numpy"))
    patch(npr, "default_rng", _rng(watch))
    patch(npr, "RandomState", watch.constructor("numpy.random.RandomState()", npr.RandomState, 0))
    try:
        yield watch
    finally:
        for owner, name, old in reversed(saved):
            setattr(owner, name, old)


def _rng(watch: Watch) -> Callable[..., Any]:
    original = np.random.default_rng

    def default_rng(seed: Any = None) -> Any:
        if seed is None:
            where = watch.law_line()
            if where is not None:
                watch.unseeded.setdefault("numpy.random.default_rng()", Counter())[where] += 1
        return original(seed)

    return default_rng


class _Digest:
    """A frame sink that hashes every frame in bus order (direction, id, data)."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()
        self.frames = 0

    def on_frame(self, msg: can.Message, tx: bool) -> None:
        self.h.update(b"T" if tx else b"R")
        self.h.update(msg.arbitration_id.to_bytes(4, "little"))
        self.h.update(bytes(msg.data))
        self.frames += 1

    def service(self, budget_s: float) -> None:
        """Nothing to do between frames."""


@dataclass
class CheckReport:
    """What :func:`check_law` found."""

    spec: str
    plant: str
    ticks: int
    #: ``(what, digest, frames, faults)`` per run.
    runs: list[tuple[str, str, int, list[str]]]
    clock: dict[str, Counter[str]]
    unseeded: dict[str, Counter[str]]
    compute_us: dict[str, Any]

    @property
    def deterministic(self) -> bool:
        return len({d for _w, d, _n, _f in self.runs}) == 1

    @property
    def faulted(self) -> bool:
        return any(f for *_x, f in self.runs)

    @property
    def ok(self) -> bool:
        return self.deterministic and not self.clock and not self.unseeded and not self.faulted

    def text(self) -> str:
        first = self.runs[0][1]
        lines = [f"check-law {self.spec} on {self.plant}: {len(self.runs)} lockstep runs of {self.ticks} ticks"]
        if self.deterministic:
            lines.append(
                f"  deterministic     yes: trace digest {first[:16]} from {', '.join(w for w, *_ in self.runs)}"
            )
        else:
            differ = [w for w, d, *_ in self.runs[1:] if d != first]
            lines.append(f"  deterministic     NO: {', '.join(differ)} gave another trace than {self.runs[0][0]}")
        lines.append("  wall clock        " + (_calls("READ", self.clock) if self.clock else "not read"))
        lines.append(
            "  random numbers    "
            + (_calls("UNSEEDED", self.unseeded) if self.unseeded else "none from an unseeded generator")
        )
        faults = [f"{w}: {'; '.join(f)}" for w, _d, _n, f in self.runs if f]
        lines.append("  faults            " + ("; ".join(faults) if faults else "none"))
        c = self.compute_us
        if c.get("p50") is not None:
            lines.append(
                f"  compute per tick  p50 {c['p50']:.1f} us, p99 {c['p99']:.1f} us, max {c['max']:.1f} us "
                "(the application, the law included; first run)"
            )
        if self.clock or self.unseeded:
            lines.append("  (a watched call's own cost is in the compute time of the law that made it)")
        lines.append("check-law: OK" if self.ok else "check-law: NOT fit for replay tests (see above)")
        return "\n".join(lines)


def _calls(word: str, table: dict[str, Counter[str]]) -> str:
    parts = []
    for name, where in sorted(table.items()):
        top = ", ".join(f"{w} ({n} calls)" for w, n in where.most_common(2))
        parts.append(f"{name} from {top}")
    return f"{word}: " + "; ".join(parts)


def _one_run(resolved: Any, app: Any) -> tuple[str, int, list[str], dict[str, Any]]:
    from canrig.firmware_py.loop import LockstepLoop
    from canrig.rig_sim.node import RigNode
    from canrig.rig_sim.service import RigService
    from canrig.tools.bus.specs import BusSpec

    spec = BusSpec.direct()
    ctrl_bus, rig_bus = spec.open(), spec.open()
    sink = _Digest()
    try:
        rig = RigService(rig_bus, RigNode(resolved.rig))
        rig.start()
        loop = LockstepLoop(
            ctrl_bus,
            app,
            rate_hz=resolved.run.rate_hz,
            ticks=resolved.run.ticks,
            params=resolved.controller.controller,
            idle=rig.service,
            sink=sink,
            bringup=resolved.controller.bringup,
        )
        loop._perf = _PERF  # the unwatched clock: the stack walk of a watched call is not the law's time
        res = loop.run()
    finally:
        ctrl_bus.shutdown()
        rig_bus.shutdown()
    faults = [str(f) for f in res.faults] + ([f"refused: {res.refused}"] if res.refused else [])
    return sink.h.hexdigest(), sink.frames, faults, res.app_us or {}


def check_law(spec: str, plant: str, config: Path | None = None, duration_s: float = 1.0) -> CheckReport:
    """Run the law three times and watch it (see the module docstring).

    :raises ConfigError: for a spec that cannot be loaded or a bad configuration (exit 2).
    """
    from canrig.firmware_py.config import build_app
    from canrig.tools.run.config import resolve

    watch = Watch()
    with watching(watch):
        overrides = {"plant": plant, "law": spec, "duration_s": duration_s, "mode": "lockstep"}
        resolved = resolve(config, {**overrides, "rig": "inproc", "bus": "direct"})
        law_cls = resolved.controller.law_cls
        assert law_cls is not None
        module = law_cls.__module__
        top = module.split(".")[0]
        watch.modules = {module} | (
            {m for m in sys.modules if m == top or m.startswith(top + ".")} if top != "canrig" else set()
        )
        first = build_app(resolved.controller)
        d1, n1, f1, compute = _one_run(resolved, first)
        d2, n2, f2, _ = _one_run(resolved, build_app(resolved.controller))
        first.reset()
        d3, n3, f3, _ = _one_run(resolved, first)
    runs = [
        ("run 1 (a fresh instance)", d1, n1, f1),
        ("run 2 (another fresh instance)", d2, n2, f2),
        ("run 3 (run 1's instance after reset())", d3, n3, f3),
    ]
    return CheckReport(spec, plant, resolved.run.ticks, runs, watch.clock, watch.unseeded, compute)


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    from canrig.firmware_py.apps import APPS

    p = subparsers.add_parser(
        "check-law",
        help="check that a law is deterministic, reads no clock and draws no unseeded random numbers",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("spec", metavar="SPEC", help="the law: a registered name, FILE.py:CLASS or MODULE:CLASS")
    p.add_argument("--plant", choices=sorted(APPS), default="sea", help="plant to run it on (default sea)")
    p.add_argument("--config", type=Path, metavar="FILE", help="configuration file ([controller.law] and the rest)")
    p.add_argument("--duration", type=positive_float, default=1.0, metavar="S", help="length of each run (default 1 s)")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    p.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    report = check_law(args.spec, args.plant, args.config, args.duration)
    print(report.text())
    return 0 if report.ok else 1
