"""Units from flexwing's naming rule: a quantity's name ends with its unit (``sweep_deg``,
``flutter_speed_ms``, ``q_divergence_pa``); figures and result files read the unit from it."""

from __future__ import annotations

# name suffix -> unit, longest suffix first when matching
SUFFIX_UNITS: dict[str, str] = {
    "deg": "deg",
    "rad": "rad",
    "ms": "m/s",
    "hz": "Hz",
    "pa": "Pa",
    "kgm2": "kg m2",
    "kg": "kg",
    "m": "m",
    "s": "s",
    "n": "N",
    "nm": "N m",
    "kgm3": "kg/m3",
    "fraction": "1",
    "fractions": "1",
    "ratio": "1",
    "ratios": "1",
    "percent": "%",
    "crv": "rad",  # Cartesian rotation vector
    "pos": "m",
    "positions": "m",
    "displacement": "m",
    "displacements": "m",
}
# names without a unit suffix that still have one
NAMED_UNITS: dict[str, str] = {
    "rho": "kg/m3",
    "dt": "s",
    "alpha": "1",  # Newmark-beta numerical damping
    "newmark_alpha": "1",
    "cl": "1",
    "cdi": "1",
    "omega": "rad/s",
    "pos": "m",
    "displacement": "m",
    "displacements": "m",
    "t_end": "s",
    "kinetic_energy": "J",
    "strain_energy": "J",
    "linear_momentum": "kg m/s",
    "angular_momentum": "kg m2/s",
}
FRAMES = ("A", "B", "G", "FD")  # a trailing frame tag (pos_A) is not a unit
ORDINAL_PLURALS = {"frequencies": "frequency", "speeds": "speed", "ratios": "ratio"}


def unit_of(name: str) -> str | None:
    """The unit a quantity's name states ('sweep_deg' -> 'deg', 'mass_span_fraction' -> '1',
    'cg_percent_root_chord' -> '% root chord'), None when it states none."""
    head, _, tail = name.rpartition("_")
    if head and tail in FRAMES:
        name = head
    key = name.lower()
    if key in NAMED_UNITS:
        return NAMED_UNITS[key]
    parts = key.split("_")
    if "percent" in parts[:-1]:  # 'cg_percent_root_chord'
        return "% " + " ".join(parts[parts.index("percent") + 1 :])
    if len(parts) > 1 and parts[-1] in SUFFIX_UNITS:
        return SUFFIX_UNITS[parts[-1]]
    return None


def quantity_label(name: str, first: bool = False) -> str:
    """An axis label from a quantity's name: 'sweep_deg' -> 'sweep (deg)', 'frequencies_hz'
    with ``first`` (an array's first entry) -> '1st frequency (Hz)'."""
    unit = unit_of(name)
    parts = name.split("_")
    if unit not in (None, "1") and name.lower() not in NAMED_UNITS:  # 'fraction' stays a word
        cut = parts.index("percent") if "percent" in parts[:-1] else len(parts) - 1
        parts = parts[:cut]
    if first:
        parts = [ORDINAL_PLURALS.get(p, p) for p in parts]
        parts.insert(0, "1st")
    numbered = [p for p in parts if p.isdigit()]
    if numbered:  # 'frequency_1_hz' -> '1st frequency (Hz)'
        parts = [ordinal(int(numbered[0]))] + [p for p in parts if not p.isdigit()]
    words = " ".join(parts)
    return f"{words} ({'-' if unit == '1' else unit})" if unit else words


def ordinal(n: int) -> str:
    """1st, 2nd, 3rd, 4th, ..., 11th, 12th, 13th, 21st."""
    tail = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{tail}"
