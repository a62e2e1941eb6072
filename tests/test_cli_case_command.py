"""cli.core.case_command and case_outputs: every command on a case has the shared options."""

import pytest

from flexwing.cli import main

WRITERS = {"static": "out", "simulate": "out", "modes": "out", "divergence": "out_dir"}


@pytest.mark.parametrize("name", ["aero", "static", "simulate", "trim", "divergence", "modes",
                                  "mass"])  # fmt: skip
def test_the_shared_options(name):
    params = {p.name: p for p in main.commands[name].params}
    assert params["case"].required and params["sets"].multiple
    assert params["as_json"].is_flag and params["insist"].is_flag
    if name in WRITERS:
        assert params[WRITERS[name]].opts == ["--out"] and params["overwrite"].is_flag
    else:
        assert "--out" not in {o for p in params.values() for o in p.opts}
    if "rho" in params:
        assert params["rho"].default is None  # the case's rho unless given
