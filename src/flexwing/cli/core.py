"""The shared core of the command modules: case loading with ``--set`` overrides, the common
options, flexwing's errors and usage errors as one line and exit status 2, JSON on stdout,
warnings on stderr and the ``--out DIR`` writer of the single-result commands.

Checks of the numbers given on the command line live in flexwing.checks (the sweep uses them
too); this module is presentation only and nothing outside flexwing.cli imports it.
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Callable, Sequence
from functools import wraps
from pathlib import Path
from typing import Any

import click

from flexwing.errors import CaseError, FlexwingError
from flexwing.io.atomic import atomic_write_json, plain
from flexwing.io.outdir import claims_out_dir
from flexwing.limits import INSIST_FLAG


def friendly(fn: Callable) -> Callable:
    """Turn flexwing's own errors into a one-line message and exit status 2."""

    @wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except FlexwingError as exc:
            click.echo(f"flexwing: error: {exc}", err=True)
            sys.exit(2)

    return wrapper


def emit_json(obj: dict) -> None:
    """A result on stdout as indented JSON (numpy arrays and scalars as lists and numbers)."""
    click.echo(json.dumps(plain(obj), indent=2))


def reported_as_json(data: dict, as_json: bool, warnings: Sequence[str] = ()) -> bool:
    """The warnings on stderr and, with --json, ``data`` on stdout: True when the command has
    nothing more to print."""
    print_warnings(warnings)
    if as_json:
        emit_json(data)
    return as_json


def report(out: dict, as_json: bool, show: Callable[[dict], None], warnings=()) -> None:
    """A command's result: the warnings on stderr, then ``out`` as JSON with --json, else
    printed by ``show``."""
    if not reported_as_json(out, as_json, warnings):
        show(out)


def echo_written(files: Sequence, indent: str = "") -> None:
    """The files a command wrote, one ``wrote PATH`` line each."""
    for f in files:
        click.echo(f"{indent}wrote {f}")


def print_table(table: Any) -> None:
    """A rich table on stdout (80 columns wide when stdout is not a terminal)."""
    from rich.console import Console

    Console().print(table)


TERMINAL_COLUMNS = 80  # the text output fits an 80-column terminal


def echo_wrapped(line: str) -> None:
    """Echo a one-line sentence folded at TERMINAL_COLUMNS, each continuation indented four
    columns more than the first line (paths and numbers are never split)."""
    if len(line) > TERMINAL_COLUMNS:
        lead = line[: len(line) - len(line.lstrip())]
        line = "\n".join(_folded(line.strip(), lead))
    click.echo(line)


def _folded(text: str, lead: str) -> list[str]:
    """``text`` in lines of at most TERMINAL_COLUMNS, broken after a clause (',', ';', ':')
    where one fits, between words where not: 'V = 30 m/s' stays on one line."""
    import re
    import textwrap

    lines: list[str] = []
    line = ""
    for clause in re.split(r"(?<=[,;:]) ", text):
        if line and len(f"{line} {clause}") <= TERMINAL_COLUMNS:
            line = f"{line} {clause}"
            continue
        if line:
            lines.append(line)
        indent = lead + "    " if lines else lead
        wrapped = textwrap.wrap(clause, TERMINAL_COLUMNS, initial_indent=indent,
                                subsequent_indent=lead + "    ", break_long_words=False,
                                break_on_hyphens=False)  # fmt: skip
        lines += wrapped[:-1]
        line = wrapped[-1]
    return [*lines, line]


def print_warnings(warnings: Sequence[str]) -> None:
    """Results outside the model (structure.validity, aero.validity): one line each, stderr."""
    for w in warnings:
        print(f"flexwing: warning: {w}", file=sys.stderr)


def load_case(case: str, sets: tuple[str, ...], insist: bool = False, flow: bool = False):
    """CASE (a built-in name or a TOML file) with its ``--set`` overrides, as an Aircraft; with
    ``flow`` (a run in the air) its lattice within the size limits (model.size.check_lattice)."""
    from flexwing.cases import get_case
    from flexwing.model.casefile import parse_overrides
    from flexwing.model.size import check_lattice

    aircraft = get_case(case, parse_overrides(sets), insist=insist)
    if flow:
        check_lattice(aircraft, insist)
    return aircraft


def load_flow_case(case: str, sets: tuple[str, ...], insist: bool, rho: float | None):
    """CASE with its ``--set`` overrides for a run in the air: (Aircraft, air density), the
    lattice within the size limits, --rho else the case's rho."""
    aircraft = load_case(case, sets, insist, flow=True)
    return aircraft, case_rho(aircraft, rho)


def write_summary(out: dict, files: Sequence, path: Path) -> None:
    """A command's JSON summary at ``path``: ``out`` with ``files`` and ``path`` itself (as
    strings) under "files", in ``out`` too."""
    out["files"] = [str(f) for f in files] + [str(path)]
    atomic_write_json(path, out)


def case_header(aircraft) -> dict:
    """The first keys of every result's JSON: the case's name and its parameters."""
    return {"case": aircraft.name, "parameters": aircraft.parameters}


def write_out(out: str | None, kind: str, aircraft, result, parameters: dict) -> list:
    """--out DIR: HDF5 result, figures and VTK files (flexwing.io.write_outputs)."""
    if out is None:
        return []
    from flexwing.io import write_outputs

    return write_outputs(out, kind, aircraft, result, parameters=parameters)


case_argument = click.argument("case")
set_option = click.option(
    "--set", "sets", multiple=True, metavar="KEY=VALUE", help="Override a case parameter."
)
json_option = click.option("--json", "as_json", is_flag=True, help="Print JSON on stdout.")
out_option = click.option(
    "--out", default=None, metavar="DIR", help="Write HDF5 results, figures and VTK files to DIR."
)
insist_option = click.option(
    INSIST_FLAG, "insist", is_flag=True, help="Run a case beyond the size limits (flexwing.limits)."
)
overwrite_option = click.option(
    "--overwrite", is_flag=True, help="Write over the finished run in --out DIR (else refused)."
)
no_progress_option = click.option("--no-progress", is_flag=True, help="No progress bar on stderr.")


def out_dir_option(help: str) -> Callable:
    """``--out DIR`` of a command whose function takes it as ``out_dir``."""
    return click.option("--out", "out_dir", default=None, metavar="DIR", help=help)


def n_modes_option(default: int) -> Callable:
    """``--n-modes N``: the vibration modes kept in a linear model."""
    return click.option("--n-modes", type=int, default=default, show_default=True,
                        help="Vibration modes kept.")  # fmt: skip


def wake_chords_option(default: float, help: str) -> Callable:
    """``--wake-chords L``: the frozen wake's length (chords) of a linear UVLM model."""
    return click.option("--wake-chords", type=float, default=default, show_default=True, help=help)


RHO_HELP = (
    "Air density (kg/m3) [default: the case's rho: a case file's, 1.0 for ricketts-doggett, "
    "else sea level 1.225]."
)
rho_option = click.option("--rho", type=float, default=None, help=RHO_HELP)


def case_command(name: str | None = None) -> Callable[[Callable], click.Command]:
    """The top of a command on a case: ``flexwing NAME CASE --set KEY=VALUE``, the
    command's own options below it, then ``case_outputs``."""

    def decorate(fn: Callable) -> click.Command:
        return click.command(name)(case_argument(set_option(fn)))

    return decorate


def case_outputs(
    writes: str | None = None,
    *,
    out: Callable | None = out_option,
    out_param: str = "out",
    can_resume: bool = False,
) -> Callable[[Callable], Callable]:
    """The bottom of a command on a case: ``--json [--out DIR --overwrite] --insist``,
    flexwing's errors as one line (``friendly``). ``writes``: the command's name for the output
    folder, claimed (io.outdir.claims_out_dir) when given; ``out`` its --out option (None: the
    command lists its own --out and --overwrite) and ``out_param`` the argument's name."""

    def decorate(fn: Callable) -> Callable:
        if writes is not None:
            fn = claims_out_dir(writes, out=out_param, can_resume=can_resume)(fn)
        fn = insist_option(friendly(fn))
        if writes is not None and out is not None:
            fn = out(overwrite_option(fn))
        return json_option(fn)

    return decorate


class OneLineErrors(click.Group):
    """Usage errors (unknown flag, bad flag value, missing argument) as one line on stderr and
    exit status 2, like flexwing's own errors, instead of click's usage block; Ctrl-C as one
    line and exit status 130 (``interrupted``)."""

    def make_context(self, *args, **kwargs):
        with _one_line_usage_errors(), interrupted():
            return super().make_context(*args, **kwargs)

    def invoke(self, ctx):
        with _one_line_usage_errors(), interrupted():
            return super().invoke(ctx)


def run_alone(command: click.Command) -> None:
    """``python -m flexwing.cli.NAME``: the command run as ``flexwing NAME`` is, through the
    group's handling (OneLineErrors: usage errors in one line, Ctrl-C as exit status 130)."""
    group = OneLineErrors("flexwing", commands=[command])
    group.main([command.name, *sys.argv[1:]], prog_name="flexwing")


@contextlib.contextmanager
def interrupted():
    """A KeyboardInterrupt (Ctrl-C; a run's own, with what it kept) as "flexwing: <its
    message>" on stderr and exit status 130, not click's "Aborted!" and 1."""
    try:
        yield
    except KeyboardInterrupt as exc:
        click.echo(f"flexwing: {str(exc) or 'interrupted'}", err=True)
        sys.exit(130)


@contextlib.contextmanager
def _one_line_usage_errors():
    try:
        yield
    except click.UsageError as exc:
        if isinstance(exc, getattr(click.exceptions, "NoArgsIsHelpError", ())):
            raise  # bare "flexwing": the help text
        click.echo(f"flexwing: error: {' '.join(exc.format_message().split())}", err=True)
        sys.exit(2)


def refuse_unused(names: Sequence[str], need: str) -> None:
    """A flag given on the command line that this run would not read is refused (it was
    ignored without a word): the first of ``names`` (the command's parameter names) given,
    as "--FLAG: got VALUE; expected NEED", ``need`` saying what would read it."""
    from click.core import ParameterSource

    ctx = click.get_current_context()
    for name in names:
        if ctx.get_parameter_source(name) == ParameterSource.COMMANDLINE:
            (flag,) = (p.opts[0] for p in ctx.command.params if p.name == name)
            raise CaseError(flag, ctx.params[name], need)


def case_rho(aircraft, rho: float | None) -> float:
    """--rho when given, else the case's air density (``rho`` of the case file or the built-in
    case, else sea level 1.225 kg/m3): one default for every command on the same case."""
    return float(aircraft.rho if rho is None else rho)


def word_table(title: str, heads: tuple[str, ...], rows: list[tuple[str, ...]], left=()) -> Any:
    """A rich table whose cells wrap between words and whose columns are never narrower than
    their longest word or number (rich would cut '16.32' to '16.3...'); ``left``: the headers
    of the left-aligned (text) columns, the others are right-aligned numbers."""
    from rich.table import Table

    table = Table(title=title)
    for k, head in enumerate(heads):
        widest = max((len(w) for r in rows for w in str(r[k]).split()), default=0)
        table.add_column(head, justify="left" if head in left else "right", min_width=widest)
    for r in rows:
        table.add_row(*r)
    return table
