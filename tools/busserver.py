"""``python -m canrig.tools.busserver``: an alias kept for scripts written before the move; the command
lives in :mod:`canrig.tools.bus.server` (and is ``canrig busserver``)."""

from canrig.tools.bus.server import main

if __name__ == "__main__":
    raise SystemExit(main())
