"""The body-frame structural drivers take their march keywords as **options (forwarded to one
list): a misspelt one is refused before any work, by the name of the function called."""

from __future__ import annotations

import pytest

from flexwing.structure import body_frame as bf


@pytest.mark.parametrize("driver", ["simulate_free_flight", "simulate_prescribed_frame"])
def test_a_misspelt_keyword_is_refused_by_the_drivers_name(driver):
    with pytest.raises(TypeError, match=rf"^{driver}\(\) .*'tol_residul'"):
        getattr(bf, driver)(None, 1.0, 0.1, None, tol_residul=1e-9)  # no structure looked at
