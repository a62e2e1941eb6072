"""Checkpoints of earlier formats: mapped onto today's when their data allow it, else refused
with one line naming the file, its format version and what to do.

Version 1 (before the one moving-frame driver, commit 86b5b6f): the inertial-frame
integrators stored the beam as (pos_A, psi, y, a), the nodal positions and rotations, their
velocities and accelerations in the inertial frame, with the mean-axes velocity ``beta`` and the
attitude ``quat`` of a free structure. For a clamped structure frame A never moved (beta = 0
and quat = 1 at every step), so the inertial state is the state relative to a frame at rest:
eta_dot = y, a_rel = a, beta = beta_dot = 0, chi = 1, pos_G = 0 (the moving-frame march with A
at rest is the clamped Newmark scheme: it reproduced the inertial-frame histories to 8e-14 m).
A free structure's version-1 state splits its motion differently (no frame rows, no beta_dot),
so it is refused.

Version 2: the moving-frame march (``structure.body_frame.frame_arrays``: pos_A, psi, eta_dot,
beta, chi, pos_G, a_rel, beta_dot).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from flexwing.errors import CaseError

CHECKPOINT_VERSION = 2
# the history records version 1 did not have, at their value for a frame at rest
AT_REST_RECORDS: dict[str, NDArray] = {"beta_dot": np.zeros(6), "frame_pos_G": np.zeros(3)}
WHAT_TO_DO = "rerun without --resume (with --overwrite to replace the folder's finished run)"


def checkpoint_version(attrs: Mapping, state_names) -> int:
    """The format version of a checkpoint: its ``version`` attribute; files written before it
    existed are version 2 when they hold the moving-frame state (eta_dot), else version 1."""
    if "version" in attrs:
        return int(attrs["version"])
    return 2 if "eta_dot" in state_names else 1


def refuse(path: str | os.PathLike, version: int, why: str) -> CaseError:
    """The one-line refusal of a checkpoint that cannot be resumed."""
    return CaseError(
        f"--resume from {os.fspath(path)}",
        f"checkpoint format version {version}",
        f"version {CHECKPOINT_VERSION} ({why}): {WHAT_TO_DO}",
    )


def frame_never_moved(arrays: Mapping[str, NDArray], rows: list[dict]) -> bool:
    """Version 1: the frame stayed at rest (a clamped run): beta = 0 and quat = 1 throughout.
    Exact comparisons: a clamped run stored these constants; a free one's differ from step 1."""
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    rigid = [np.asarray(r["rigid_velocity"]) for r in rows if "rigid_velocity" in r]
    attitude = [np.asarray(r["quaternion"]) for r in rows if "quaternion" in r]
    return (
        int(arrays["k"]) >= 1
        and not np.any(arrays["beta"])
        and np.array_equal(arrays["quat"], identity)
        and all(not np.any(b) for b in rigid)
        and all(np.array_equal(q, identity) for q in attitude)
    )


def upgrade_checkpoint(
    path: str | os.PathLike, version: int, arrays: dict[str, NDArray], rows: list[dict]
) -> tuple[dict[str, NDArray], list[dict]]:
    """Today's (version 2) marching state and history rows of a checkpoint of ``version``, or
    CaseError (``refuse``) when its data cannot be mapped (module docstring)."""
    if version == CHECKPOINT_VERSION:
        return arrays, rows
    if version > CHECKPOINT_VERSION:
        raise refuse(path, version, "written by a newer flexwing")
    if version != 1 or not {"y", "a", "beta", "quat"} <= set(arrays):
        raise refuse(path, version, "an unknown layout")
    if not frame_never_moved(arrays, rows):
        raise refuse(path, version, "a free-flying or unstarted inertial-frame run: not mappable")
    state = {k: v for k, v in arrays.items() if k not in ("y", "a", "beta", "quat")}
    state.update(eta_dot=arrays["y"], a_rel=arrays["a"], beta=np.zeros(6), beta_dot=np.zeros(6),
                 chi=np.array([1.0, 0.0, 0.0, 0.0]), pos_G=np.zeros(3))  # fmt: skip
    rows = [{**{k: v.copy() for k, v in AT_REST_RECORDS.items()}, **r} for r in rows]
    return state, rows
