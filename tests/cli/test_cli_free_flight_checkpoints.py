"""simulate of a free-flying case checkpoints every --checkpoint-every steps, as the clamped and
structural runs do (the flag was not passed to the free-flight march: 100 whatever was given)."""

from __future__ import annotations

from click.testing import CliRunner

from flexwing.cli import main
from flexwing.io import history

SMALL = ["--set", "n_elements=10", "--set", "m_chordwise=3"]


def test_free_flight_checkpoints_every_n_steps(tmp_path, monkeypatch):
    written = []
    write = history.write_checkpoint

    def counted(*args, **kw):
        written.append(args[0])
        return write(*args, **kw)

    monkeypatch.setattr(history, "write_checkpoint", counted)
    args = ["simulate", "sfw", *SMALL, "--speed", "30", "--dt", "0.01", "--time", "0.04",
            "--initial", "undeformed", "--alpha", "3", "--no-progress", "--out", str(tmp_path),
            "--checkpoint-every", "2"]  # fmt: skip
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    assert len(written) == 3, written  # steps 2 and 4, and the end
