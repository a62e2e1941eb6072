"""The free-flying aircraft linearised about its trim at every speed (paper section III.B).

At each speed V the aircraft is trimmed in level flight (coupling/trim.py: incidence alpha,
elevon deflection delta, thrust T, deformed shape), and the coupled model of Eq. (9) is built
about that equilibrium: the lattice deformed and its elevons deflected, the stream at alpha in
frame A, the reference-loading terms of the lifting lattice (linear/loading.py), the turning of
the load-transfer arms, the thrust following the reference node (d F_T = T [e_x x] d theta) and
the structural tangent at the deformed state. Gravity is a dead load: through the tangent of the
prestressed structure it gives the rigid rotations their pendulum terms (the weight turns
relative to the body), which with the speed dependence of the loads brings in the phugoid.

Generalised coordinates with one meaning at every speed (``trim_basis``): the rigid-body modes
at each trim state (the same combination of unit translations and rotations as at the
reference: exact rigid motions of the deformed aircraft) and the elastic modes at the trim state
matched to those of the undeformed aircraft, with M and K projected at each trim state
(Galerkin: the rigid rows keep the prestress terms of the tangent).
"""

from __future__ import annotations

import copy
import dataclasses
import multiprocessing
import os
import pickle
import shutil
import tempfile
import threading
import time
import weakref
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor, TimeoutError
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from flexwing.coupling.trim import TrimResult, start_aero_stiffness, trim_problem, trim_sweep
from flexwing.linear.assemble import CoupledModel, coupled_model
from flexwing.linear.beam import LinearBeam, linear_beam
from flexwing.linear.flight_states import flight_dynamics_states
from flexwing.linear.scheduled import ScheduledModel, array_bytes
from flexwing.linear.statespace import DiscreteStateSpace
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import BeamState, mass_matrix, reference_state
from flexwing.structure.modal import modal_analysis, rigid_body_modes
from flexwing.threads import worker_threads


def thrust_stiffness(n_dof: int, node: int, thrust_N: float) -> sp.csr_matrix:
    """d F / d eta (n_dof, n_dof) of a thrust T along -x that turns with ``node``:
    F = -T R e_x, d F = T [e_x x] d theta."""
    ex = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # [e_x x]
    K = sp.lil_matrix((n_dof, n_dof))
    K[6 * node : 6 * node + 3, 6 * node + 3 : 6 * node + 6] = thrust_N * ex
    return K.tocsr()


def trim_basis(aircraft: Aircraft, basis: LinearBeam, state: BeamState,
               mass: sp.spmatrix | None = None) -> LinearBeam:  # fmt: skip
    """Generalised coordinates at a deformed ``state`` with the meaning of ``basis`` (the
    reference): for a free aircraft the same combination of unit rigid motions, taken about the
    deformed state (exact rigid motions of the deformed body), and the elastic modes at
    ``state`` matched one-to-one and in sign to the reference ones by their mass-weighted MAC.
    (The reference shapes themselves are a poor Ritz basis at a deformed state of a shear-stiff
    beam: rotated sections turn their bending into shear strain, and the projected frequencies
    lock up.) ``mass``: ``mass_matrix`` at ``state`` when the caller has it."""
    s = aircraft.structure
    nr = 6 if s.is_free else 0
    Phi = basis.Phi.copy()
    if nr:
        ref_rigid = rigid_body_modes(s, reference_state(s))
        C = np.linalg.lstsq(ref_rigid, basis.Phi[:, :6], rcond=None)[0]
        Phi[:, :6] = rigid_body_modes(s, state) @ C
    res = modal_analysis(s, state, basis.n - nr + 4, describe=False)  # spares for the matching
    M = mass_matrix(s, state) if mass is None else mass
    el_ref, el = basis.Phi[:, nr:], res.shapes[:, res.n_rigid :]
    G = el_ref.T @ (M @ el)
    mac = G**2 / np.outer(np.sum(el_ref * (M @ el_ref), 0), np.sum(el * (M @ el), 0))
    rows, cols = linear_sum_assignment(-mac)
    for i, c in zip(rows, cols, strict=True):
        Phi[:, nr + i] = np.sign(G[i, c]) * el[:, c]
    return dataclasses.replace(basis, Phi=Phi)


@dataclasses.dataclass(frozen=True)
class _Grid:
    """The speed grid of a study cut into chunks of TRIM_BATCH consecutive speeds, each
    trimmed by one continuation from the undeformed aircraft (``_TrimCache``): every trim of
    the study then depends on the grid alone, not on which process trims it or in what order
    (the chunk boundaries the same in every process: they travel with the runs)."""

    chunks: tuple[tuple[float, ...], ...]

    @property
    def speeds(self) -> list[float]:
        """Every grid speed (m/s, keyed to 1e-9 m/s), in order."""
        return [V for chunk in self.chunks for V in chunk]

    def chunk_of(self, V: float) -> tuple[float, ...] | None:
        """The chunk holding grid speed V (rounded as a key), None off the grid."""
        return next((c for c in self.chunks if V in c), None)

    def nearest(self, V: float) -> float:
        """The grid speed nearest V, the lower of two as near (an off-grid trim's start)."""
        return min(self.speeds, key=lambda v: (abs(v - V), v))


def _speed_grid(speeds: NDArray, size: int | None = None) -> _Grid:
    """``_Grid`` of ``speeds`` (sorted, keyed to 1e-9 m/s) in chunks of ``size`` (TRIM_BATCH)."""
    keys = sorted({round(float(V), 9) for V in np.atleast_1d(speeds)})
    n = TRIM_BATCH if size is None else int(size)
    return _Grid(tuple(tuple(keys[i : i + n]) for i in range(0, len(keys), n)))


@dataclasses.dataclass
class _TrimCache:
    """The trims of one process of a study: a grid speed's by the continuation over its chunk
    from the undeformed aircraft with the study's start stiffness (``_start_stiffness`` at the
    lowest speed of the grid, with the other processes when ``folder`` is shared), the whole
    chunk trimmed at once; an off-grid speed's (a crossing's probe) alone from the trim at the
    nearest grid speed. So every trim is the same bit for bit whoever computes it."""

    aircraft: Aircraft
    rho: float
    grid: _Grid
    trims: dict = dataclasses.field(default_factory=dict)
    problem: object = None  # trim_problem of the aircraft, built at the first trim here
    folder: str | None = None  # the study's shared folder for the start stiffness
    K_a1: NDArray | None = None  # the start stiffness, once built

    def at(self, V: float) -> TrimResult:
        key = round(float(V), 9)
        if key not in self.trims:
            if self.problem is None:
                self.problem = trim_problem(self.aircraft, None, 0)
            chunk = self.grid.chunk_of(key)
            if chunk is None:
                start = self.at(self.grid.nearest(key))
                self.trims[key] = trim_sweep(self.aircraft, [key], self.rho, start=start,
                                             rigid_lift=False, problem=self.problem)[0]  # fmt: skip
            else:
                self._trim_chunk(chunk)
        return self.trims[key]

    def _trim_chunk(self, chunk: tuple[float, ...]) -> None:
        """Trim every speed of ``chunk`` by one continuation from the undeformed aircraft."""
        if self.K_a1 is None:
            self.K_a1 = _start_stiffness(self.aircraft, self.rho, self.folder,
                                         self.grid.chunks[0][0], self.problem)  # fmt: skip
        trims = trim_sweep(self.aircraft, chunk, self.rho, aero_stiffness_1pa=self.K_a1,
                           rigid_lift=False, problem=self.problem)  # fmt: skip
        for V, tr in zip(chunk, trims, strict=True):
            self.trims.setdefault(V, tr)  # a trim given by the caller is kept


def model_about_trim(
    aircraft: Aircraft,
    tr: TrimResult,
    basis: LinearBeam,
    wake_chords: float = 10.0,
    alpha: float = 0.01,
    gamma_dot_order: int = 2,
    reference_node: int = 0,
    controls: Sequence[str] | None = None,
) -> CoupledModel:
    """The coupled model about one trim (module docstring); ``controls`` as for coupled_model
    (default every control surface; a stability study needs none)."""
    state = tr.equilibrium.state
    M = mass_matrix(aircraft.structure, state)  # for the basis and the model's modal mass
    a = np.radians(tr.alpha_deg)
    deflections = {e: float(np.radians(tr.elevon_deg)) for e in tr.elevons}
    return coupled_model(
        aircraft,
        basis.n,
        wake_chords,
        alpha,
        gamma_dot_order,
        state=state,
        V_dir_A=(np.cos(a), 0.0, np.sin(a)),
        deflections=deflections,
        load_stiffness=thrust_stiffness(aircraft.structure.n_dof, reference_node, tr.thrust_N),
        basis=trim_basis(aircraft, basis, state, mass=M),
        controls=controls,
        mass=M,
    )


MODEL_CACHE_BYTES = 1e9  # models a trimmed study keeps: its sweeps revisit every speed


def _cache_size(model: CoupledModel, n_speeds: int) -> int:
    """Every speed of the study and a bisection's worth more, within MODEL_CACHE_BYTES (a study
    whose sweeps pass the grid more than once rebuilt 119 of its 191 SFW models with 12 kept)."""
    fits = int(MODEL_CACHE_BYTES // max(array_bytes(model), 1))
    return max(12, min(n_speeds + 24, fits))


def trimmed_model(
    aircraft: Aircraft,
    speeds_ms: NDArray,
    rho: float,
    n_modes: int = 16,
    wake_chords: float = 10.0,
    alpha: float = 0.01,
    gamma_dot_order: int = 2,
    trims: dict | None = None,
    controls: Sequence[str] | None = None,
    workers: int | None = None,
) -> ScheduledModel:
    """A ScheduledModel about the trim at every speed it is asked for (trims cached; ``trims``
    may hold precomputed ones, keyed by speed). ``workers``: trim and build the model of every
    speed of ``speeds_ms`` on that many processes (``_Prebuild``: this process's run now, the
    workers' taken as they are written); None builds lazily, a grid speed's trim with the
    rest of its chunk of TRIM_BATCH speeds (``_TrimCache``: a trim that fails anywhere in the
    chunk fails the request, its message naming the speed that failed)."""
    structure = aircraft.structure
    opts = (wake_chords, alpha, gamma_dot_order, 0, controls)

    speeds = np.atleast_1d(np.asarray(speeds_ms, float))
    built, coming = {}, None
    if workers is not None:
        coming = _Prebuild(aircraft, speeds, float(rho), n_modes, opts, workers)
        built = coming.here
    cache = coming.cache if coming else _TrimCache(aircraft, float(rho), _speed_grid(speeds))
    cache.trims.update(trims or {})
    basis = coming.basis if coming else linear_beam(structure, reference_state(structure), n_modes)

    def build(V: float) -> CoupledModel:
        got = None if coming is None else coming.take(V)  # a worker's, once it is written
        if got is not None:
            cache.trims.setdefault(round(V, 9), got[0])
            return got[1]
        return model_about_trim(aircraft, cache.at(V), basis, *opts)

    V0 = float(np.min(speeds))
    ref = built[round(V0, 9)][1] if round(V0, 9) in built else build(V0)
    sched = TrimmedModel(build, ref, _cache_size(ref, len(speeds)), reference_speed=V0,
                         coming=coming, trim_cache=cache)  # fmt: skip
    for V in np.round(np.sort(speeds), 9):  # in speed order: the cache keeps the latest
        if V in built:
            sched._cache[float(V)] = built[V][1]
    sched.references = cache.trims
    return sched


@dataclasses.dataclass
class TrimmedModel(ScheduledModel):
    """The ScheduledModel of ``trimmed_model``, with the worker runs in flight (``coming``) to
    which ``prefetch`` hands speeds off the grid."""

    coming: _Prebuild | None = None
    trim_cache: _TrimCache | None = None  # the trims of this process (``_TrimCache``)

    def prefetch(self, speeds_ms: Sequence[float]) -> None:
        """Trim and model the speeds not yet built, every other one on the workers, the rest
        here now, each from the trim at the nearest grid speed (as ``build``: the same trims
        whoever builds them); no-op without workers. For the probes of the crossings, which
        otherwise come one by one."""
        if self.coming is None or self.coming.workers < 2:
            return
        known = set(self._cache) | set(self.references) | set(self.coming.run_of)
        known |= set(self.coming.late)
        todo = sorted({self._key(V) for V in speeds_ms} - known)
        if not todo:
            return
        away = todo[1::2]
        grid = self.trim_cache.grid
        starts = {grid.nearest(V): self.trim_cache.at(grid.nearest(V)) for V in away}
        self.coming.submit(np.array(away), starts)
        for V in todo[::2]:
            self.at(V)


def _trimmed_chunk(aircraft: Aircraft, speeds: NDArray, rho: float, n_modes: int, opts: tuple,
                   workers: int, folder: str | None = None, starts: dict | None = None,
                   basis: LinearBeam | None = None, shared: tuple[str, float] | None = None,
                   down: NDArray | None = None, keep: bool = False, grid: _Grid | None = None,
                   cache: _TrimCache | None = None,
                   ) -> list[tuple[TrimResult, CoupledModel]]:  # fmt: skip
    """The trim (``_TrimCache``: by chunks of the speed ``grid``, default ``down`` and
    ``speeds`` as one grid) and the model at every one of ``speeds``: one worker's share of
    ``prebuilt``, with its share of the threads; ``starts`` ({grid V: trim}): the trims at the
    grid speeds nearest ``speeds`` (off the grid: a crossing's probes), each trimmed alone from
    its own. With a ``folder``, each (trim, model) is written there as soon as it is built
    (``_post``; the list returned is then empty; ``keep``: returned, not written), and each
    speed is claimed before its model is built (``_claim``), the run ending where another
    process has claimed the rest (``_Prebuild.steal``). ``down``: speeds (descending) built
    first the same way, from the top of this process's run down to where the parent, building
    them upwards, has claimed (``_Prebuild``: the first worker run). ``shared`` (folder, V):
    the study's start stiffness built with the other processes (``_start_stiffness``) instead
    of by each alone. ``cache``: this process's trims, when the caller keeps them."""
    out: list[tuple[TrimResult, CoupledModel]] = []
    down = np.asarray([] if down is None else down, float)
    with worker_threads(workers):
        if basis is None:
            basis = linear_beam(aircraft.structure, reference_state(aircraft.structure), n_modes)
        if cache is None:
            grid = _speed_grid(np.concatenate([down, speeds])) if grid is None else grid
            cache = _TrimCache(aircraft, rho, grid, folder=None if shared is None else shared[0])
        cache.trims.update(starts or {})
        claims = folder is not None and not starts
        for run in (down, speeds):
            for V in map(float, run):
                if claims and not _claim(folder, V):
                    break  # this speed and the rest of the run are another process's
                tr = cache.at(V)
                m = model_about_trim(aircraft, tr, basis, *opts)
                if folder is None or keep:
                    out.append((tr, m))
                else:
                    _post(folder, V, tr, m)
    return out


def _claim(folder: str, V: float) -> bool:
    """Claim speed V for this process (a file created exclusively): False if the other side
    (worker run or ``_Prebuild.steal``) has it."""
    return _created(_claim_path(folder, V))


def _created(path: str) -> bool:
    """Create ``path`` exclusively: False if another process has."""
    try:
        os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


STIFFNESS_BLOCK = 16  # columns of the start stiffness a process claims at a time (SFW: 120
# columns, one VLM solve each, ~5 ms; a block's own reference solve adds 1/16)


def _start_stiffness(aircraft: Aircraft, rho: float, folder: str | None, V: float,
                     problem=None) -> NDArray:  # fmt: skip
    """trim_sweep's start stiffness K_a1 (coupling.trim.start_aero_stiffness at V) built by the
    processes of a study together, each block of STIFFNESS_BLOCK columns by the one that claims
    it first (``_created``) and posted under ``folder``: whoever is faster builds more, and a
    process that starts late finds it built. A block claimed but not posted yet is built here
    as well (the same columns from the same inputs) rather than awaited; no ``folder``: every
    block built here (the same columns); ``problem``: ``trim_problem(aircraft, None, 0)``
    when the caller has it."""
    problem = trim_problem(aircraft, None, 0) if problem is None else problem
    n = len(problem.free)
    blocks = [slice(i, min(i + STIFFNESS_BLOCK, n)) for i in range(0, n, STIFFNESS_BLOCK)]

    def build(b: slice) -> NDArray:
        return start_aero_stiffness(aircraft, V, rho, columns=b, problem=problem)

    if folder is None:
        return np.concatenate([build(b) for b in blocks], axis=1)
    path = {b.start: os.path.join(folder, f"K{round(V, 9)!r}-{b.start}") for b in blocks}
    got = {}
    for b in blocks:
        if _created(path[b.start] + ".claim"):
            got[b.start] = build(b)
            with open(path[b.start] + ".tmp", "wb") as f:
                np.save(f, got[b.start], allow_pickle=False)
            os.replace(path[b.start] + ".tmp", path[b.start] + ".npy")
    for b in blocks:
        if b.start not in got:
            try:
                got[b.start] = np.load(path[b.start] + ".npy", allow_pickle=False)
            except FileNotFoundError:
                got[b.start] = build(b)
    return np.concatenate([got[b.start] for b in blocks], axis=1)


def _claim_path(folder: str, V: float) -> str:
    return os.path.join(folder, f"{round(float(V), 9)!r}.claim")


TRIM_BATCH = 6  # speeds of a chunk of the grid (``_Grid``), trimmed by one continuation from
# the undeformed aircraft before their models are built (the first model posted after 6
# trims). SFW 60 speeds, CPU s (one process, 1 thread): one continuation over all 190 Newton
# iterations; chunks of 6, each from the undeformed aircraft, 219 (0.57 against 0.53 s for
# chunks of 6 chained, ~1 % of the study); a chunk trimmed by two processes where they meet
# costs ~0.05 s more


def _posted(folder: str, V: float) -> str:
    return os.path.join(folder, f"{round(V, 9)!r}.pkl")


def _post(folder: str, V: float, tr: TrimResult, model: CoupledModel) -> None:
    """(trim, model) at V written under ``folder`` (large arrays as files, ``_to_files``),
    renamed into place once complete."""
    tmp = os.path.join(folder, f".{round(V, 9)!r}.tmp")
    with open(tmp, "wb") as f:
        pickle.dump((tr, _to_files(model, folder)), f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, _posted(folder, V))


def _collect(folder: str, V: float, posted_at: list[float] | None = None,
             ) -> tuple[TrimResult, CoupledModel] | None:  # fmt: skip
    """What ``_post`` wrote at V (file removed), or None when it is not there; the time it was
    written (its mtime) appended to ``posted_at``."""
    path = _posted(folder, V)
    try:
        with open(path, "rb") as f:
            if posted_at is not None:
                posted_at.append(os.fstat(f.fileno()).st_mtime)
            tr, model = pickle.load(f)
    except FileNotFoundError:
        return None
    os.unlink(path)
    return tr, _from_files(model)


FILE_BYTES = 1 << 18  # a worker's lattice arrays above this come back as files, not pickles


@dataclasses.dataclass(frozen=True)
class _Saved:
    path: str


def _to_files(model: CoupledModel, folder: str) -> CoupledModel:
    """The model with each lattice array of FILE_BYTES or more (mostly the output forces,
    which the roots never read: 7 of a model's 8.4 MB for the SFW) saved under ``folder`` and
    named by its path: pickled back in kilobytes instead of copied through the pipe."""
    uvlm = copy.copy(model.uvlm)
    for f in dataclasses.fields(uvlm):
        a = getattr(uvlm, f.name)
        if isinstance(a, np.ndarray) and a.nbytes >= FILE_BYTES:
            fd, path = tempfile.mkstemp(suffix=".npy", dir=folder)
            with os.fdopen(fd, "wb") as out:
                np.save(out, a, allow_pickle=False)
            setattr(uvlm, f.name, _Saved(path))
    return dataclasses.replace(model, uvlm=uvlm)


def _from_files(model: CoupledModel) -> CoupledModel:
    """``_to_files`` undone: each saved array mapped copy-on-write (its pages read when first
    used, writes private) and its file removed (the mapping outlives it)."""
    for f in dataclasses.fields(model.uvlm):
        a = getattr(model.uvlm, f.name)
        if isinstance(a, _Saved):
            setattr(model.uvlm, f.name, np.load(a.path, mmap_mode="c", allow_pickle=False))
            os.unlink(a.path)
    return model


def _file_folder() -> str:
    """A private folder for ``_to_files``: in memory (/dev/shm) where there is one."""
    shm = "/dev/shm" if os.path.isdir("/dev/shm") else None
    return tempfile.mkdtemp(prefix="flexwing-models-", dir=shm)


TRACKING_SHARE = 0.45  # the roots and crossings of the grid against its trims and models,
# all here (SFW study, CPU s at load 13, tracking overlapping the workers: ~3.3 s against
# ~9 s for the 60 models; 0.65 while the dense eigensolves and the serial probes were here);
# above the balance since this process builds the top of the worker run when it would wait
# (``_Prebuild.steal``), while the worker cannot take this process's run. (A first run of one
# trim batch, the rest stolen as this process would wait, was slower at load 8-9: 10-11
# speeds stolen one by one, 0.5 CPU-s more here, and the worker idle ~1 s at the end.)


def _runs(speeds: NDArray, workers: int) -> list[NDArray]:
    """``speeds`` (ascending) cut into ``workers`` contiguous runs, the first (this process's,
    which then tracks the roots alone) shorter so that every process ends together: n_0 B + T
    = n_k B with T = TRACKING_SHARE n B, n_0 = n (1 - TRACKING_SHARE (workers - 1)) / workers
    (at least one speed)."""
    n = len(speeds)
    if workers == 1:
        return [speeds]
    n0 = max(1, min(n - workers + 1, round(n * (1 - TRACKING_SHARE * (workers - 1)) / workers)))
    return [speeds[:n0], *np.array_split(speeds[n0:], workers - 1)]


def _shared_top(runs: list[NDArray]) -> list[NDArray]:
    """``_runs`` with this process's run as long again, from the bottom of the first worker
    run (which keeps a speed at least): that worker builds it from its top down, this
    process from its bottom up (``_Prebuild``), so at equal rates they meet where ``_runs``
    cut it, and a worker faster than this process builds more of it, a slower one less."""
    if len(runs) < 2:
        return runs
    extra = min(len(runs[0]), len(runs[1]) - 1)
    return [np.concatenate([runs[0], runs[1][:extra]]), runs[1][extra:], *runs[2:]]


def prebuilt(aircraft: Aircraft, speeds: NDArray, rho: float, n_modes: int, opts: tuple,
             workers: int) -> dict[float, tuple[TrimResult, CoupledModel]]:  # fmt: skip
    """{V: (trim, model)} at every speed: the ascending speeds cut into ``workers`` contiguous
    runs (``_runs``: this process's shorter), each trimmed and modelled on its own process,
    the first in this one while the others run on ``_pool`` (one run: the serial study).
    Every trim is that of its chunk of the grid (``_TrimCache``: one continuation from the
    undeformed aircraft a chunk), so the result is the same bit for bit whatever the number
    of workers and whichever process built each speed."""
    coming = _Prebuild(aircraft, speeds, rho, n_modes, opts, workers)
    return {V: coming.take(V) or coming.here[V] for V in coming.order}


class _Prebuild:
    """``prebuilt`` in flight: this process's run built at once (``here``), up to where the
    first worker run, building it from its top down first (but its first speed), has claimed
    (``down``: that worker's, so a worker faster than this process builds more of it); the
    worker runs each write every (trim, model) as it is built (``_post``), which ``take``
    waits for, so the roots of the first speeds are followed while the worker builds the
    next. A run whose worker died is built in this process (and the pool replaced)."""

    def __init__(self, aircraft: Aircraft, speeds: NDArray, rho: float, n_modes: int,
                 opts: tuple, workers: int) -> None:  # fmt: skip
        speeds = np.sort(np.asarray(speeds, float))
        self.workers = max(1, min(int(workers), len(speeds)))
        self.order = [round(float(V), 9) for V in speeds]
        runs = _shared_top(_runs(speeds, self.workers))
        self.args = [(aircraft, run, rho, n_modes, opts, self.workers) for run in runs]
        self.folder = _file_folder() if self.workers > 1 else None
        shared = None if self.folder is None else (self.folder, float(speeds[0]))
        self.grid = _speed_grid(speeds)  # the trims' chunks, the same in every process
        self.cache = _TrimCache(aircraft, float(rho), self.grid, folder=self.folder)
        self.ended: list[float] = []  # perf_counter when each worker run ended
        self.futures: list = []  # the worker runs', submitted while this process works
        self._submitting = None  # the thread submitting them while a pool starts
        down = runs[0][1:][::-1]  # this process's run but its first speed (the reference),
        # which the first worker run builds from its top down until it meets this process's
        # claims (``_trimmed_chunk``)
        if self.workers > 1 and _quick_start(self.workers - 1):
            self._submit_runs(self.args[1:], None, shared, down)
        elif self.workers > 1:  # a forkserver's start waits for its imports
            self._submitting = threading.Thread(
                target=self._submit_runs, args=(self.args[1:], None, shared, down), daemon=True
            )
            self._submitting.start()
        self.run_of = {round(float(V), 9): k for k, a in enumerate(self.args[1:])
                       for V in a[1]}  # fmt: skip
        self.late: dict[float, tuple[TrimResult, CoupledModel]] = {}
        self.starts: dict[int, dict] = {}  # run -> its speeds' own start trims (``submit``)
        self.basis = linear_beam(aircraft.structure, reference_state(aircraft.structure),
                                 n_modes)  # fmt: skip
        t0 = time.perf_counter()
        self.here = {round(float(tr.speed_ms), 9): (tr, m) for tr, m in
                     _trimmed_chunk(*self.args[0], folder=self.folder, basis=self.basis,
                                    keep=True, cache=self.cache)}  # fmt: skip
        self._built_s = (time.perf_counter() - t0) / max(1, len(self.here))
        # the top of this process's run that the first worker run claimed: its, to take
        self.down = [V for V in map(float, runs[0]) if round(V, 9) not in self.here]
        self.run_of.update({round(V, 9): 0 for V in self.down})
        self.stolen = 0  # speeds of the first worker run built here (``steal``)
        self.waited_s = 0.0  # wall time this process waited for a worker's model
        self.run_claimed = False  # its worker has claimed the rest of it
        self.posted_at: list[float] = []  # when the first worker run wrote each model taken
        self.build_s = [self._built_s]  # wall seconds a speed built here (trim + model)
        self._left_take = time.perf_counter()  # when ``take`` last returned
        self.follow_s: list[float] = []  # wall seconds between takes: following the roots
        if self.folder is not None:
            weakref.finalize(self, shutil.rmtree, self.folder, True)

    def _submit_runs(self, runs: list[tuple], starts: dict | None,
                     shared: tuple[str, float] | None, down: NDArray | None = None,
                     ) -> None:  # fmt: skip
        """The worker runs submitted to ``_pool`` (on a thread: the first study in a process
        waits here for the pool to start), the first with ``down`` (``_trimmed_chunk``); a
        run that cannot be submitted is left without a future (None: ``take`` builds it
        here)."""
        for i, a in enumerate(runs):
            f, first = None, down if i == 0 else None
            try:
                f = _pool(self.workers - 1).submit(_trimmed_chunk, *a, self.folder, starts,
                                                   None, shared, first, False,
                                                   self.grid)  # fmt: skip
            except (BrokenProcessPool, OSError, RuntimeError):  # no process could start
                _POOLS.pop(self.workers - 1, None)
            finally:
                self.futures.append(f)
            if isinstance(f, Future):
                f.add_done_callback(_stamp(self.ended))  # holds the list, not self

    def _future(self, k: int):
        """Worker run k's future once the runs are submitted; None if it could not be."""
        self._submitted()
        return self.futures[k]

    def _submitted(self) -> None:
        if self._submitting is not None:
            self._submitting.join()

    def submit(self, speeds: NDArray, starts: dict) -> None:
        """One more worker run: ``speeds`` off the grid, each trimmed from the trim at its
        nearest grid speed (``starts``: {grid V: trim})."""
        self._submitted()
        k = len(self.futures)
        a = self.args[0][0], speeds, *self.args[0][2:]
        self._submit_runs([a], starts, None)
        self.args.append(a)
        self.starts[k] = starts
        self.run_of.update({round(float(V), 9): k for V in speeds})

    def take(self, V: float) -> tuple[TrimResult, CoupledModel] | None:
        """(trim, model) of a worker's speed V, waiting for it (building the top of the first
        worker run here meanwhile: ``steal``); None if V is not a worker's (or was taken)."""
        key = round(float(V), 9)
        self.follow_s.append(time.perf_counter() - self._left_take)
        try:
            return self._take(key)
        finally:
            self._left_take = time.perf_counter()

    def _take(self, key: float) -> tuple[TrimResult, CoupledModel] | None:
        if key in self.late:
            return self.late.pop(key)
        k = self.run_of.pop(key, None)
        if k is None:
            return None
        while True:
            if key in self.late:  # stolen (``steal``)
                return self.late.pop(key)
            got = _collect(self.folder, key, self.posted_at if k == 0 else None)
            if got is not None:
                self.cache.trims.setdefault(key, got[0])
                return got
            if k == 0 and self._steal_pays(key) and self.steal(key):
                continue
            future = self._future(k)
            t0 = time.perf_counter()
            try:
                if future is not None:
                    future.result(timeout=WAIT_S)
            except TimeoutError:
                self.waited_s += time.perf_counter() - t0
                continue
            except BrokenProcessPool:  # a worker died (memory?): its run here, a new pool
                _POOLS.pop(self.workers - 1, None)
            got = _collect(self.folder, key)  # the run has ended: written, or never
            if got is not None:
                return got
            self._build_here(k, key)
            return self.late.pop(key)

    def steal(self, key: float) -> bool:
        """Trim (its chunk, ``_TrimCache``) and model here the highest speed of the first
        worker run that its worker has not claimed (``_claim``; the one awaited, ``key``,
        last), instead of waiting for the worker, which ends its run below it: False when the
        worker has claimed the rest."""
        run = self.args[1][1] if len(self.args) > 1 and not self.run_claimed else []
        for V in run[::-1]:
            Vk = round(float(V), 9)
            if Vk != key and self.run_of.get(Vk) != 0:
                continue  # taken, or stolen already
            if not _claim(self.folder, Vk):
                self.run_claimed = True
                return False
            a = self.args[0]
            t0 = time.perf_counter()
            ((tr, m),) = _trimmed_chunk(a[0], np.array([float(V)]), *a[2:], basis=self.basis,
                                        cache=self.cache)  # fmt: skip
            self.build_s.append(time.perf_counter() - t0)
            self.run_of.pop(Vk, None)
            self.late[Vk] = (tr, m)
            self.stolen += 1
            return True
        return False

    def _steal_pays(self, key: float) -> bool:
        """Whether building one more of the first worker run here ends the study sooner than
        waiting: this process's roots still to follow (speeds from ``key`` on, at its wall
        time a speed between takes) plus one build here (its wall time a speed) end before the
        worker's speeds not yet written (at the worker's wall time a model, from when it wrote
        them). Else the worker ends first, and a speed built here only leaves it idle at the
        end while the roots of that speed and the rest are followed (this process's core the
        loaded one, say). True until there are
        rates to compare (two models written, a speed followed)."""
        if len(self.posted_at) < 2 or not self.follow_s:
            return True
        worker_s = (self.posted_at[-1] - self.posted_at[0]) / (len(self.posted_at) - 1)
        run = [round(float(V), 9) for V in self.args[1][1]]
        todo = [V for V in run if self.run_of.get(V) == 0 or V == key]
        unwritten = sum(not os.path.exists(_posted(self.folder, V)) for V in todo)
        to_follow = len(self.order) - self.order.index(key)
        follow_s = float(np.median(self.follow_s[-8:]))
        return to_follow * follow_s + float(np.median(self.build_s)) < unwritten * worker_s

    def _build_here(self, k: int, key: float) -> None:
        """Run k's speeds still to come (``key`` and those not yet taken): what its worker
        wrote, the rest built in this process (``late``)."""
        todo = []
        for V in [*(self.down if k == 0 else []), *self.args[1 + k][1]]:
            Vk = round(float(V), 9)
            if Vk == key or self.run_of.get(Vk) == k:
                self.run_of.pop(Vk, None)
                got = _collect(self.folder, Vk)
                if got is None:
                    todo.append(float(V))
                else:
                    self.late[Vk] = got
        a = self.args[1 + k]
        starts = self.starts.get(k)
        for tr, m in _trimmed_chunk(a[0], np.array(todo), *a[2:], None, starts, self.basis,
                                    cache=self.cache) if todo else []:  # fmt: skip
            self.late[round(float(tr.speed_ms), 9)] = (tr, m)


def _stamp(ended: list[float]):
    """A done callback appending the perf_counter when a worker run ends to ``ended``: it
    holds that list only, so a dropped study's finalize removes its folder at once (a callback
    holding the study makes a cycle future -> callback -> study, freed at the next gc)."""
    return lambda _: ended.append(time.perf_counter())


WAIT_S = 0.002  # polling interval for a worker's next model


_POOLS: dict[int, ProcessPoolExecutor] = {}


def _pool(n: int) -> ProcessPoolExecutor:
    """A pool of ``n`` processes kept for the next study (their imports and compiled kernels
    are the start-up cost), started as ``_start_method`` says."""
    if n not in _POOLS:
        ctx = multiprocessing.get_context(_start_method())
        if ctx.get_start_method() == "forkserver":
            ctx.set_forkserver_preload(["flexwing.analysis.trimmed"])
        if not _POOLS:
            _at_exit_before_pools(_end_workers)
        init = own_session if _parent_outlives_thread(ctx.get_start_method()) else None
        _POOLS[n] = ProcessPoolExecutor(n, mp_context=ctx, initializer=init)
    return _POOLS[n]


def _parent_outlives_thread(start_method: str) -> bool:
    """Whether a pool's workers started now from this thread may end with their parent
    (``own_session``): the kernel's PR_SET_PDEATHSIG follows the thread that forked, not the
    process, so the workers of a pool forked (or spawned) on another thread than the main one
    would be killed when that thread ends (the kept pool then broken at the next study); a
    forkserver's workers are the server's children."""
    return start_method == "forkserver" or threading.current_thread() is threading.main_thread()


def _at_exit_before_pools(fn) -> None:
    """Call fn at this process's exit before concurrent.futures waits for its pools' running
    calls (its exit hook, registered when it was imported, runs after those registered later:
    threading's exit hooks run last first); no-op where that hook cannot be had."""
    register = getattr(threading, "_register_atexit", None)
    if register is not None:
        register(fn)


def _end_workers() -> None:
    """End the workers of every pool at this process's exit: a worker in a session of its own
    (``own_session``) no longer gets the terminal's Ctrl-C, and the exit would wait for it to
    finish its run (SFW study interrupted after 0.7-1.5 s: the exit 0.2-0.3 s with the worker in
    this session, 2.9-3.0 s in its own); its run serves no one now. A pool with no call in
    flight is left to its own shutdown (killed idle workers leak its queues' semaphores: the
    resource tracker's warning at exit)."""
    for pool in list(_POOLS.values()):
        if not getattr(pool, "_pending_work_items", True):
            continue
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.kill()


AUTOGROUP = "/proc/sys/kernel/sched_autogroup_enabled"
PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when its parent ends


def sessions_share_cpu(path: str = AUTOGROUP) -> bool:
    """Whether the scheduler shares the cores between sessions before the processes in each
    (Linux autogroup: ``path`` reads 1): then a study's processes in one session together get
    one session's part of a loaded machine."""
    try:
        with open(path) as f:
            return f.read().strip() == "1"
    except OSError:  # not Linux, or no autogroup
        return False


def own_session() -> None:
    """A worker's initializer: where sessions share the cores (``sessions_share_cpu``), the
    worker in a session of its own, so that the study's two processes are two sessions, as
    they are two processes: beside one busy process of another session, this process and its
    worker in one session shared that session's part, about one core between them (SFW study
    at load 5: 0.53-0.65 cores in one session against 0.70-0.96 in two). The worker then ends
    with its parent (``_end_with_parent``), which a signal to the parent's process group no
    longer reaches."""
    if not sessions_share_cpu() or not _end_with_parent():
        return
    if os.getppid() == 1:  # the parent ended before the signal was set: no study to serve
        os._exit(0)
    try:
        os.setsid()
    except OSError:  # a process group leader already: stays in its session
        pass


def _end_with_parent() -> bool:
    """SIGKILL this process when its parent ends (Linux prctl PR_SET_PDEATHSIG); False where
    that cannot be set."""
    import ctypes
    import signal

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def start_workers(workers: int) -> None:
    """Start the pool of a study on ``workers`` processes now if it forks (``_start_method``:
    numba's threads not started yet, so call this first, before ``threads.blas_threads``):
    its workers then start with this process's imports; no-op otherwise (a forkserver starts
    on a thread once the study submits)."""
    n = int(workers) - 1
    if n >= 1 and n not in _POOLS and _start_method() == "fork":
        _numba_target_ready()  # inherited by the workers: not paid again by each
        _pool(n).submit(int)  # forks every worker of a fork pool at once


def _numba_target_ready() -> None:
    """Initialise numba's CPU target (its registries and LLVM context: ~0.3 CPU-s, paid at the
    first compiled call of a process, even one loaded from the cache); it starts no thread, so
    a fork after it is safe, and the forked workers start with it done."""
    from numba.core.registry import cpu_target

    cpu_target.target_context.refresh()


def _start_method() -> str:
    """Fork while this process has not started numba's threads (the workers then start with
    its imports, in milliseconds instead of ~1.2 CPU-s; once numba has launched its GNU OpenMP
    threads, even by numba.set_num_threads alone, a forked child that runs a parallel kernel is
    terminated); else forkserver (the server only imports this module), or spawn."""
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and not _numba_threads_started():
        return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


def _numba_threads_started() -> bool:
    """Whether numba has launched its threading layer in this process (True if unknown)."""
    from numba.np.ufunc import parallel

    return bool(getattr(parallel, "_is_initialized", True))


def _quick_start(n: int) -> bool:
    """A pool of ``n`` that is running or starts by fork: submitted to at once, not on a
    thread (a fork from a thread while this one holds numba's compiler lock would hang the
    worker on it)."""
    return n in _POOLS or _start_method() == "fork"


def free_flight_state_space(
    aircraft: Aircraft, V: float, rho: float = 1.225, axes: str = "FD", **kw
) -> DiscreteStateSpace:
    """Trim at V, build the model about the trim (``trimmed_model`` with ``kw``: n_modes,
    wake_chords, ...) and return it in flight-dynamics states (linear/flight_states.py)."""
    sched = trimmed_model(aircraft, [float(V)], rho, **kw)
    tr = next(iter(sched.references.values()))
    model = sched.reference
    ss = model.state_space(float(V), rho)
    alpha = float(np.radians(tr.alpha_deg))
    out = flight_dynamics_states(ss, model, alpha, V, aircraft, tr.equilibrium.state, axes)
    out.info.update({"elevon_deg": tr.elevon_deg, "thrust_N": tr.thrust_N})
    return out
