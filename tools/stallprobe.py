"""``python -m canrig.tools.stallprobe``: an alias kept for scripts written before the move; the command
lives in :mod:`canrig.tools.measure.stallprobe` (and is ``canrig stallprobe``)."""

from canrig.tools.measure.stallprobe import main

if __name__ == "__main__":
    raise SystemExit(main())
