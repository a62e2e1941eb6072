"""Built-in cases, and ``get_case`` which resolves a built-in name or a TOML case file."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from pathlib import Path

from flexwing.cases.ricketts_doggett import ricketts_doggett
from flexwing.cases.sfw import sfw
from flexwing.errors import CaseError
from flexwing.model.parts import Aircraft

BUILTIN: dict[str, Callable[..., Aircraft]] = {
    "ricketts-doggett": ricketts_doggett,
    "sfw": sfw,
}
BEAMS = {"ricketts-doggett": 1, "sfw": 2}  # beams of n_elements each (sfw: two wings)
KIND_WORDS = {bool: "true or false", int: "an integer", float: "a number", str: "a word"}


def builtin_parameters(name: str) -> dict[str, object]:
    """Parameters of a built-in case and their defaults."""
    sig = inspect.signature(BUILTIN[name])
    return {k: p.default for k, p in sig.parameters.items()}


def same_kind(default: object, value: object) -> bool:
    """A value of the kind of a built-in parameter's default: a bool for a bool, an integer for
    an int, a number for a float; anything for another default."""
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, float):
        return isinstance(value, int | float) and not isinstance(value, bool)
    return True


def coerce_parameter(name: str, key: str, text: object, default: object) -> object:
    if not isinstance(text, str):
        return text
    from flexwing.model.casefile import parse_value  # TOML, else the text itself

    value = parse_value(text)
    if not same_kind(default, value):
        kind = KIND_WORDS.get(type(default), f"a {type(default).__name__}")
        raise CaseError(f"{name}.{key}", text, f"{kind} (default {default!r})")
    return float(value) if isinstance(default, float) else value


def get_case(
    case: str, overrides: Mapping[str, object] | None = None, insist: bool = False
) -> Aircraft:
    """A built-in case by name (``ricketts-doggett``) or a TOML case file by path, with
    ``overrides`` (parameter -> value, values may be strings as given to ``--set``). A mesh
    whose structure would not fit in memory is refused before it is built (model.size), unless
    ``insist``."""
    overrides = dict(overrides or {})
    if case in BUILTIN:
        from flexwing.model.size import check_elements

        params = builtin_parameters(case)
        kwargs = {}
        for key, text in overrides.items():
            if key not in params:
                raise CaseError(f"{case} parameter", key, f"one of {', '.join(sorted(params))}")
            kwargs[key] = coerce_parameter(case, key, text, params[key])
        n = kwargs.get("n_elements", params["n_elements"])
        check_elements("n_elements", n, n * BEAMS[case], insist)
        return BUILTIN[case](**kwargs)
    path = Path(case)
    if path.suffix.lower() == ".toml" or path.exists():
        from flexwing.model.casefile import load_case

        return load_case(path, {k: str(v) for k, v in overrides.items()}, insist=insist)
    raise CaseError("CASE", case, f"a built-in case ({', '.join(BUILTIN)}) or a .toml case file")


__all__ = ["BUILTIN", "builtin_parameters", "get_case", "ricketts_doggett", "sfw"]
