"""``python -m canrig.tools.faultmatrix``: an alias kept for scripts written before the move; the command
lives in :mod:`canrig.tools.measure.faultmatrix` (and is ``canrig faultmatrix``)."""

from canrig.tools.measure.faultmatrix import main

if __name__ == "__main__":
    raise SystemExit(main())
