"""The exception root of canrig, and what the ``canrig`` command does with each family.

Every error canrig raises on purpose derives from :class:`CanrigError`, next to the built-in it
refines (a configuration error is still a :class:`ValueError`, a lost bus still a
:class:`ConnectionError`), as python-can roots its own tree in :class:`can.CanError`. The families:

===================================================  ================================================  ====
family                                               raised when                                       exit
===================================================  ================================================  ====
:class:`~canrig.runtime.configfile.ConfigError`      a configuration file or value is invalid          2
:class:`~canrig.dbc.errors.ContractError`            the DBC (or EDS) is missing or malformed          2
:class:`PluginError`                                 a plug-in spec names no usable class              2
:class:`~canrig.dbc.errors.FrameError`               a received frame violates the contract (counted)  1
``canrig.firmware_py.errors.*``                      the controller's run-time errors (watchdog,       1
                                                     drive fault; a refused start exits 2)
``canrig.rig_sim.service.BusLost``                   the rig's bus connection failed                   1
``canrig.tools`` errors                              bad command-line values, unreadable traces (2),   2/1
                                                     a report that cannot be made (1)
===================================================  ================================================  ====

The command line catches :class:`CanrigError` once and prints one line; :attr:`CanrigError.exit_code`
is the status it exits with.
"""

from __future__ import annotations

__all__ = ["CanrigError", "PluginError"]


class CanrigError(Exception):
    """Root of every error canrig raises on purpose.

    :cvar exit_code: status of the ``canrig`` command when this error ends it (2: the input was bad
        and nothing ran; 1: something failed while running).
    """

    exit_code: int = 1


class PluginError(CanrigError, ValueError):
    """A plug-in spec (``FILE.py:CLASS``, ``module:CLASS`` or an entry-point name) names no usable
    class: no such file, module, name or class, its import failed, or it lacks a protocol member
    (:mod:`canrig.runtime.plugins`). The input was bad and nothing ran: exit status 2."""

    exit_code = 2
