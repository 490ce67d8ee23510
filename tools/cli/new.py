"""``canrig new law NAME --plant P``: a folder with a law of your own, its tests and a golden replay."""

from __future__ import annotations

import argparse
from pathlib import Path

from canrig.tools.cli.common import UsageError

__all__ = ["add_subparser"]

DESCRIPTION = """\
Write a new project folder holding a control law of your own, ready to run and to test.
"""

LAW_DESCRIPTION = """\
Write the folder DIR (default ./NAME), which must not exist yet, with:

  NAME.py                 the law: class Name (my_pd -> MyPd), a PD body that tracks the plant's
                          reference (SEA: PD on the motor with link damping and gravity
                          compensation; arm2: PD per joint with gravity and inertia feed-forward),
                          its gains in a frozen dataclass Params
  config.toml             [run] law = "./NAME.py:Name", the gains in [controller.law]
  pyproject.toml          [tool.canrig] goldens = "tests/goldens" (canrig's pytest plugin)
  README.md, .gitignore
  tests/test_NAME.py      the law on its own, and a 3 s lockstep run that must settle
  tests/goldens/P-NAME/   a 2 s lockstep run of the law, recorded now (config.toml, trace,
                          metrics.json), which the pytest plugin replays as a test

`pytest` in DIR passes at once; after an intended change of the law, `pytest --canrig-update`
records the golden again.

  canrig new law my_pd --plant sea
  cd my_pd && pytest && canrig run --config config.toml

Exit status: 0 written, 2 NAME is not a lower-case module name (or shadows one), or DIR exists
(nothing is overwritten).
"""


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "new",
        help="write a new project: a law of your own with its tests and a golden replay",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(title="what", dest="what", metavar="WHAT")
    sub.required = True
    law = sub.add_parser(
        "law",
        help="a law file with a PD body, config.toml, pyproject.toml and tests (a golden replay among them)",
        description=LAW_DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    law.add_argument("name", metavar="NAME", help="the law's module name, lower case (my_pd): NAME.py, class MyPd")
    law.add_argument("--plant", required=True, choices=("sea", "arm2"), help="the plant the law is for")
    law.add_argument("--dir", type=Path, metavar="DIR", help="the folder to create (default: ./NAME)")
    law.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    law.set_defaults(func=_main)


def _main(args: argparse.Namespace) -> int:
    from canrig.tools.scaffold.law import ScaffoldError, new_law

    try:
        made = new_law(args.name, args.plant, args.dir)
    except ScaffoldError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {made.folder}/ (law {made.cls} for the {args.plant}):")
    for rel in made.files:
        print(f"  {rel}")
    print(f"golden {made.golden}: recorded, {made.replay}")
    print(f"next: cd {made.folder} && pytest")
    return 0
