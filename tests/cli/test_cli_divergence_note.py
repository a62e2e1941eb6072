"""flexwing divergence with one incidence (|alpha| once) says its DI q_D is not taken to
alpha -> 0 (the table only listed 'alphas [1.0]'; on a coarse wing it is 13 % off the limit)."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from flexwing.cli import main

RD = ["divergence", "ricketts-doggett", "--set", "n_elements=4", "--set", "m_chordwise=2"]


@pytest.mark.parametrize("alphas, noted", [("1", True), ("1,-1", True), ("0.5,1", False)])
def test_one_incidence_is_noted(alphas, noted):
    r = CliRunner().invoke(main, [*RD, "--alphas", alphas])
    assert r.exit_code == 0, r.output
    assert ("not taken to alpha -> 0" in " ".join(r.output.split())) is noted
