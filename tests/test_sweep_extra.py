"""Without the sweep extra, `flexwing sweep` says in one line which extra to install (it ended
in a 28-line ModuleNotFoundError traceback); its help lists the registered analyses."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from flexwing import cli

# Python as after the README's first install, for dask and distributed: the path finder on
# sys.meta_path is wrapped so that it finds neither ("absent"), or refuses them by raising as an
# import hook or a broken install does ("refused"); either way `import dask` raises the import
# system's own ModuleNotFoundError (nothing of flexwing is patched)
WITHOUT_DASK = textwrap.dedent("""
    import sys
    from importlib.machinery import PathFinder

    class WithoutDask(PathFinder):
        @classmethod
        def find_spec(cls, name, path=None, target=None):
            if name.partition(".")[0] in ("dask", "distributed"):
                if sys.argv[1] == "refused":
                    raise ModuleNotFoundError(f"No module named {name!r}", name=name)
                return None
            return super().find_spec(name, path, target)

    sys.meta_path[sys.meta_path.index(PathFinder)] = WithoutDask
    try:
        import dask
    except ModuleNotFoundError as exc:
        assert exc.name == "dask", exc
    else:
        raise SystemExit("dask imported")
    from flexwing.cli import main
    main(sys.argv[2:])
""")


@pytest.mark.parametrize("how", ["absent", "refused"])
def test_a_missing_sweep_extra_is_one_line_naming_it(tmp_path, how):
    """The refused import ended in a traceback from importlib.util.find_spec."""
    out = tmp_path / "out"
    args = ["sweep", "ricketts-doggett", "--analysis", "modes", "--param", "sweep_deg=0",
            "--out", str(out)]  # fmt: skip
    run = subprocess.run([sys.executable, "-c", WITHOUT_DASK, how, *args], capture_output=True,
                         text=True, timeout=120)  # fmt: skip
    err = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(err) == 1, run.stderr
    assert "missing: dask, distributed" in err[0] and "flexwing[sweep]" in err[0], err
    assert not out.exists()


def test_sweep_help_lists_trim_as_registered(capsys):
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "when it lands" not in text and "flutter, trim" in text
