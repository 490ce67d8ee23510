"""``python -m canrig.tools.memwatch``: an alias kept for scripts written before the move; the command
lives in :mod:`canrig.tools.measure.memwatch` (and is ``canrig memwatch``)."""

from canrig.tools.measure.memwatch import main

if __name__ == "__main__":
    raise SystemExit(main())
