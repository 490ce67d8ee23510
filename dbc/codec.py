"""Frame codec built from the DBC.

A :class:`~canrig.dbc.message_codec.MessageCodec` encodes and decodes one message with its signals as a
tuple in DBC order. For protected messages (those with a ``crc`` signal in the last byte) the CRC
is not part of the tuple: ``encode`` seals the frame and ``decode`` checks it.

:func:`get_codec` returns the codec both ends use for every frame they send or receive. Its
backends:

``compiled`` (the default)
    per-message functions generated once from the DBC at load time (:mod:`canrig.dbc.compiled`),
    ``struct``-based where the layout allows, bit-level otherwise; proven bit-identical to cantools
    by the test suite and several times faster (``canrig bench`` measures by how much);
``bits``
    the compiled codec with the bit-level strategy forced on every message (for tests and
    benchmarks: it is what any future, awkward layout would get);
``cantools``
    the reference: cantools encodes and decodes (:mod:`canrig.dbc.cantools_codec`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache

import cantools

from canrig.dbc import load_database
from canrig.dbc.cantools_codec import CantoolsMessageCodec
from canrig.dbc.compiled import compile_message
from canrig.dbc.message_codec import MessageCodec, Value

__all__ = ["BACKENDS", "Codec", "MessageCodec", "Value", "get_codec"]

#: Names accepted by :func:`get_codec` and :class:`Codec`.
BACKENDS = ("compiled", "bits", "cantools")


def _build(message: cantools.database.can.Message, backend: str) -> MessageCodec:
    if backend == "cantools":
        return CantoolsMessageCodec(message)
    return compile_message(message, "auto" if backend == "compiled" else "bits")


class Codec:
    """Every message of the contract, by name and by frame id.

    :param database: the cantools database.
    :param backend: one of :data:`BACKENDS`.
    :raises ValueError: for an unknown backend.
    """

    def __init__(self, database: cantools.database.can.Database, backend: str = "compiled") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"codec backend {backend!r}: must be one of {', '.join(BACKENDS)}")
        self.backend = backend
        self.by_name: dict[str, MessageCodec] = {}
        self.by_id: dict[int, MessageCodec] = {}
        for msg in database.messages:
            mc = _build(msg, backend)
            self.by_name[mc.name] = mc
            self.by_id[mc.frame_id] = mc

    def __getitem__(self, name: str) -> MessageCodec:
        return self.by_name[name]


_default_backend = ["compiled"]


def get_codec(backend: str | None = None) -> Codec:
    """The codec of the canonical DBC (built once per backend: ``get_codec() is get_codec("compiled")``).

    :param backend: ``compiled`` (the hot path), ``bits`` or ``cantools`` (the reference);
        ``None``: the default, ``compiled`` unless :func:`default_backend` says otherwise.
    :raises ValueError: for an unknown backend.
    """
    return _cached_codec(backend or _default_backend[0])


@contextmanager
def default_backend(backend: str) -> Iterator[None]:
    """Within the block, :func:`get_codec` without an argument returns *backend* (for benchmarks
    that measure what the compiled codec saves: objects built inside keep that codec)."""
    previous = _default_backend[0]
    _cached_codec(backend)  # validate now
    _default_backend[0] = backend
    try:
        yield
    finally:
        _default_backend[0] = previous


@cache
def _cached_codec(backend: str) -> Codec:
    return Codec(load_database(), backend)
