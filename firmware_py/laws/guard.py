"""What canrig puts around every law, its own and a plug-in alike: the law's failures become a
safe stop that names the law, the tick and what went wrong.

:class:`LawGuard` calls ``update(x)`` and checks the answer: an exception from the law, a NaN or
an infinity, or the wrong number of torques raises :class:`LawError`, which the loop turns into a
fault (``internal_error``) and a safe stop: zero torque, every drive disabled, ``canrig run`` exit
status 1 (:ref:`safety`). A finite demand beyond the limit is not an error: the limiter after
the guard clamps it. The guard costs one ``try`` and one finiteness test per torque.
"""

from __future__ import annotations

import math
from typing import Any

from canrig.firmware_py.errors import FirmwareError

__all__ = ["LawError", "LawGuard"]


class LawError(FirmwareError):
    """A law raised, or returned something that is not a finite torque per drive."""


class LawGuard:
    """Calls a law and checks its answer.

    :param law: the law instance (``update(x)``, ``reset()``; optional ``log_columns``/``log_row()``).
    :param spec: how the run named the law (``rise-fir``, ``./my_pd.py:PD``), for messages.
    :param n: number of torques per tick (1: one float; more: a sequence of n floats).
    """

    def __init__(self, law: Any, spec: str, n: int) -> None:
        self.law = law
        self.spec = spec
        self.n = n
        self.update = law.update
        columns = getattr(law, "log_columns", None)
        self.log_columns: tuple[str, ...] = tuple(columns) if columns else ()
        self._log_row = getattr(law, "log_row", None) if self.log_columns else None

    def reset(self) -> None:
        """The law's :meth:`reset`."""
        self.law.reset()

    def log_row(self) -> tuple[float, ...]:
        """The law's extra ``samples.csv`` values (empty without ``log_columns``).

        :raises LawError: if they do not match ``log_columns``.
        """
        if self._log_row is None:
            return ()
        row = tuple(self._log_row())
        if len(row) != len(self.log_columns):
            raise LawError(f"law {self.spec}: log_row() gave {len(row)} values for {len(self.log_columns)} log_columns")
        return row

    def _fail(self, k: int, what: str) -> LawError:
        return LawError(f"law {self.spec} at tick {k}: {what}")

    def scalar(self, k: int, x: Any) -> float:
        """One torque (Nm) from ``update(x)`` at tick *k*.

        :raises LawError: the law raised, or returned no finite number.
        """
        try:
            tau = self.update(x)
        except Exception as exc:
            raise self._fail(k, f"update() raised {type(exc).__name__}: {exc}") from exc
        try:
            value = float(tau)
        except (TypeError, ValueError):
            raise self._fail(k, f"update() returned {tau!r}, not a torque in Nm") from None
        if not math.isfinite(value):
            raise self._fail(k, f"update() returned {value} (not finite)")
        return value

    def vector(self, k: int, x: Any) -> list[float]:
        """One torque per joint (Nm) from ``update(x)`` at tick *k*.

        :raises LawError: the law raised, or returned not exactly *n* finite numbers.
        """
        try:
            taus = self.update(x)
        except Exception as exc:
            raise self._fail(k, f"update() raised {type(exc).__name__}: {exc}") from exc
        try:
            values: list[float] | None = list(map(float, taus))
        except (TypeError, ValueError):  # not iterable, or an entry that is not a number
            values = None
        if values is None or len(values) != self.n:
            raise self._fail(k, f"update() returned {taus!r}, not {self.n} torques in Nm (one per joint)")
        total = sum(values)
        if total - total != 0.0:  # a NaN or an infinity among them (or finite ones summing past the range)
            for i, v in enumerate(values):
                if not math.isfinite(v):
                    raise self._fail(k, f"update() returned {v} for joint {i + 1} (not finite)")
        return values
