"""flexwing command line: a thin layer that parses, calls the Python API, prints a table or JSON.

Every command takes CASE (a built-in case name or a TOML case file) and ``--set key=value``
overrides; ``--json`` prints a machine-readable result on stdout. Errors in the case or a solver
that does not converge end with a one-line message and exit status 2 (no traceback).

One module per command (``cli/modes.py``, ``cli/flutter.py``, ...) over the shared
``cli/core.py``; this module only gathers them into the ``flexwing`` group. Nothing outside
``flexwing.cli`` imports from it.
"""

from __future__ import annotations

import click

from flexwing.cli import (
    aero,
    control,
    divergence,
    flutter,
    import_case,
    mass,
    modes,
    sensitivity,
    simulate,
    static,
    sweep,
    trim,
)
from flexwing.cli.core import OneLineErrors

COMMANDS = (
    modes.modes,
    mass.mass,
    static.static,
    aero.aero,
    simulate.simulate,
    trim.trim,
    divergence.divergence,
    flutter.flutter,
    control.control,
    sensitivity.sensitivity,
    sweep.sweep,
    import_case.import_case,
)


@click.group(cls=OneLineErrors)
@click.version_option(package_name="flexwing")
def main() -> None:
    """flexwing: aeroelasticity and flight dynamics of very flexible aircraft."""


for _command in COMMANDS:
    main.add_command(_command)


if __name__ == "__main__":  # pragma: no cover
    main()
