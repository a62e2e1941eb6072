"""The keywords both coupled drivers take, listed once (coupling.dynamic.MarchSettings)."""

import dataclasses
import inspect

import pytest

from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
from flexwing.coupling.dynamic import MarchSettings, simulate_aeroelastic


def test_the_two_drivers_share_one_keyword_list():
    """No MarchSettings keyword is repeated in a driver's signature; both take them as **march."""
    shared = {f.name for f in dataclasses.fields(MarchSettings)}
    for fn in (simulate_aeroelastic, simulate_free_flight_aeroelastic):
        params = inspect.signature(fn).parameters
        assert not shared & set(params), fn.__name__
        assert params["march"].kind is inspect.Parameter.VAR_KEYWORD, fn.__name__


@pytest.mark.parametrize("fn", [simulate_aeroelastic, simulate_free_flight_aeroelastic])
def test_a_misspelt_keyword_is_refused_before_any_work(fn):
    """The misspelt name is in the error, raised before the aircraft is even looked at."""
    with pytest.raises(TypeError, match="tol_coupled"):
        fn(None, 30.0, 1.0, tol_coupled=1e-6)
