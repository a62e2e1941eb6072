"""``flexwing sweep CASE --analysis NAME --param name=v1,v2,... --out DIR``: parametric studies.

The click command ``sweep`` is gathered into the group by flexwing.cli; the work is
:func:`flexwing.sweep.run_sweep`.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from flexwing import checks
from flexwing.cli.core import (
    friendly,
    no_progress_option,
    print_warnings,
    reported_as_json,
    run_alone,
    word_table,
)
from flexwing.limits import INSIST_FLAG


def _pairs(values: tuple[str, ...], flag: str) -> dict[str, object]:
    from flexwing.model.casefile import parse_overrides, parse_value

    # typed, so the CLI and the API share point keys
    return {k: parse_value(v) for k, v in parse_overrides(values, flag).items()}


def _print_summary(result, analysis: str) -> None:
    from rich.console import Console

    from flexwing.sweep import get_analysis

    entry = get_analysis(analysis)
    var = entry.plot
    heads = (*result.parameters, "status", *((var,) if var else ()), "error")
    rows = []
    for rec in result.records:
        row = [str(rec["parameters"][k]) for k in result.parameters] + [rec["status"]]
        if var:
            row.append(_cell(rec["result"], var))
        row.append((rec.get("error") or "")[:80])
        rows.append(tuple(row))
    table = word_table(f"sweep: {analysis}", heads, rows, left=("status", "error"))  # 80 cols
    console = Console()
    console.print(table)
    if result.resumed_from is not None:
        console.print(_resumed(result))
    console.print(
        f"{result.n_points} points: {result.n_reused} reused, {result.n_computed} computed"
        f"{_reasons(result.recomputed)}, {result.n_failed} failed ({result.elapsed_s:.1f} s)"
    )
    for f in result.files:
        console.print(f"wrote {f}")


def _cell(result: dict, var: str) -> str:
    """A summary cell; a flutter speed of a grid that starts unstable says so (its NaN is not
    "no flutter": the onset lies below the first speed V0)."""
    value = result.get(var)
    if var == "flutter_speed_ms" and result.get("unstable_at_first_speed"):
        speeds = result.get("speed_ms") or []
        first = f" (< {speeds[0]:g} m/s)" if speeds else ""
        return f"unstable at first speed{first}"
    return "" if value is None else f"{value:.6g}"


def _resumed(result) -> str:
    """ "resumed from DIR (a finished sweep): k points reused; ...": a rerun reused points."""
    earlier = f" (a {result.earlier_run} sweep)" if result.earlier_run else ""
    return (
        f"resumed from {result.resumed_from}{earlier}: {result.n_reused} points reused; "
        "--overwrite computes every point again"
    )


def _reasons(recomputed: dict[str, int]) -> str:
    """ " (case changed: 2, new point: 1)": why the computed points were not reused."""
    if not recomputed:
        return ""
    return " (" + ", ".join(f"{why}: {n}" for why, n in sorted(recomputed.items())) + ")"


@click.command()
@click.argument("case")
@click.option(
    "--analysis",
    required=True,
    help="Registered analysis: modes, divergence, mass, flutter, trim.",
)
@click.option(
    "--param",
    "params",
    multiple=True,
    required=True,
    metavar="NAME=V1,V2,...",
    help="A swept case parameter, or option.NAME for an analysis option: a list, or "
    "start:stop:step (stop included). Repeat for more.",
)
@click.option(
    "--set", "sets", multiple=True, metavar="KEY=VALUE", help="Fixed case parameter override."
)
@click.option(
    "--option",
    "options",
    multiple=True,
    metavar="KEY=VALUE",
    help="Analysis option (modes: n_modes; flutter: speeds, rho, ...).",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="dask.distributed scheduler address; default: a local cluster; 'inline': no Dask.",
)
@click.option(
    "--dashboard-address",
    default="127.0.0.1:0",
    show_default=True,
    metavar="HOST:PORT",
    help="Where the local cluster's Dask dashboard listens (':0' for every interface).",
)
@click.option("--workers", default=2, show_default=True, help="Worker processes (local cluster).")
@click.option("--retries", default=2, show_default=True, help="Dask retries of a failed task.")
@click.option("--plot", "plot_var", default=None, help="Output drawn in sweep.png.")
@click.option("--out", required=True, metavar="DIR", help="Directory of points and results.")
@click.option(
    "--save-statespace/--no-save-statespace",
    default=None,
    help="Store each point's linear state space (.npz, .mat) in DIR/points/<key>/ "
    "[default: on for flutter].",
)
@click.option(
    "--overwrite",
    is_flag=True,
    help="Compute every point again, each written over its stored one; the earlier run's other "
    "files move to DIR/replaced-*/ once it finishes, nothing is deleted (default: resume).",
)
@click.option(INSIST_FLAG, "insist", is_flag=True, help="Run points beyond the size limits.")
@no_progress_option
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout.")
@friendly
def sweep(
    case: str,
    analysis: str,
    params: tuple[str, ...],
    sets: tuple[str, ...],
    options: tuple[str, ...],
    scheduler: str | None,
    dashboard_address: str,
    workers: int,
    retries: int,
    plot_var: str | None,
    out: str,
    save_statespace: bool | None,
    overwrite: bool,
    insist: bool,
    no_progress: bool,
    as_json: bool,
) -> None:
    """Run ANALYSIS over the cartesian product of --param values, on Dask.

    Finished points are stored in DIR/points as they complete; a rerun computes only the missing
    (or failed) points, --overwrite all of them. Writes DIR/sweep.nc (xarray/NetCDF),
    DIR/summary.csv, DIR/sweep.png and DIR/sweep.json; for flutter also each point's state
    space, DIR/points/<key>/statespace.npz and .mat. A point is reused only if its case (after
    --set), analysis, options and the flexwing version and source are unchanged; the summary
    says why the others were computed. Bad --option, --param and --set values are refused before
    any point runs. Exit status 1 if some point failed, 2 on a bad command or a folder another
    run is writing to or that holds another command's run, 130 on Ctrl-C (the finished points
    are kept: run the same command again to resume)."""
    checks.at_least("--retries", retries, 0, "retries of a failed point")
    require_sweep_extra()
    from flexwing.sweep import parse_params, run_sweep

    result = run_sweep(
        case,
        analysis,
        parse_params(params),
        out,
        sets=_pairs(sets, "--set"),
        options=_pairs(options, "--option"),
        scheduler=scheduler,
        n_workers=workers,
        retries=retries,
        plot=plot_var,
        progress=not no_progress and not as_json,
        save_statespace=save_statespace,
        dashboard_address=dashboard_address,
        overwrite=overwrite,
        insist=insist,
    )
    print_warnings(_unplotted(result, plot_var, out))
    if not reported_as_json(result.to_dict(), as_json):
        _print_summary(result, analysis)
    if result.n_failed:
        sys.exit(1)


def _unplotted(result, plot_var: str | None, out: str) -> list[str]:
    """A warning when --plot names no numeric output of the sweep (no sweep.png was drawn)."""
    if plot_var is None or any(str(f).endswith("sweep.png") for f in result.files):
        return []
    ds = result.dataset
    numeric = sorted(str(v) for v in ds.data_vars if ds[v].dtype.kind == "f")
    old = " (the sweep.png there is an earlier run's)" if (Path(out) / "sweep.png").exists() else ""
    return [f"--plot {plot_var}: not a numeric output of this sweep ({', '.join(numeric)}); "
            f"no sweep.png drawn{old}"]  # fmt: skip


SWEEP_EXTRA = ("dask", "distributed", "xarray", "h5netcdf")  # pyproject's [sweep] extra


def require_sweep_extra() -> None:
    """One line naming the extra to install when a package of the sweep extra does not import
    (instead of a ModuleNotFoundError traceback from the first worker), exit status 2."""
    missing = [m for m in SWEEP_EXTRA if not _imports(m)]
    if missing:
        click.echo(
            f"flexwing: sweep needs the sweep extra (missing: {', '.join(missing)}): "
            "pip install 'flexwing[sweep]'  (from a clone: pip install -e '.[sweep]')",
            err=True,
        )
        sys.exit(2)


def _imports(module: str) -> bool:
    """Whether ``import module`` succeeds (not only that a finder claims it: an import hook or
    a broken install refuses at import time)."""
    import importlib

    try:
        importlib.import_module(module)
    except ImportError:
        return False
    return True


if __name__ == "__main__":  # pragma: no cover - python -m flexwing.cli.sweep
    run_alone(sweep)
