"""The controller as ``python -m canrig.firmware_py`` runs it, then the modules it imported.

``python tests/controller_modules.py ARGS...`` runs the module ``canrig.firmware_py`` as ``__main__``
(what ``python -m canrig.firmware_py ARGS...`` runs, the controller alone on a bus), and when it
exits prints one last line to stdout, ``MODULES`` and the JSON list of ``sorted(sys.modules)``, then
exits with the controller's status. Nothing in canrig reads an environment variable or a flag for
this: the modules are read from inside the process, after the controller's own ``main`` returned.
"""

from __future__ import annotations

import json
import runpy
import sys

if __name__ == "__main__":
    sys.argv = ["python -m canrig.firmware_py", *sys.argv[1:]]
    status: object = 0
    try:
        runpy.run_module("canrig.firmware_py", run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        status = exc.code
    sys.stdout.flush()
    print("MODULES " + json.dumps(sorted(sys.modules)))
    sys.exit(status)
