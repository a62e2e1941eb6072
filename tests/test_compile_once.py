"""Kernels that were compiled twice (numba types a read-only array, or a strided view, apart from a
writeable C-contiguous one) are compiled once: each is called here the ways flexwing calls it, in
a fresh process (other tests' calls stay out of its dispatchers), and keeps one signature."""

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import numpy as np

    from flexwing.aero import biot_savart
    from flexwing.aero.lattice import Segments, rectangular_wing, ring_segments, with_images
    from flexwing.structure import assembly, element_kernels

    # ring/sign kept read-only by the lattice, and writeable once joined (Segments.concat)
    zeta = rectangular_wing(4.0, 1.0, 2, 3).zeta_A
    kept = ring_segments(zeta)
    joined = Segments.concat([with_images(kept, True)])
    assert not kept.ring.flags.writeable and joined.ring.flags.writeable
    p = np.array([[0.3, 0.4, 0.1], [0.6, -0.2, 0.05]])
    nrm = np.tile([0.0, 0.0, 1.0], (2, 1))
    for s in (kept, joined):
        biot_savart.normalwash_influence(p, nrm, s.a, s.b, s.ring, s.sign, 6, 1e-3)
        biot_savart.velocity_influence(p, s.a, s.b, s.ring, s.sign, 6, 1e-3)
    # a state's psi (contiguous) and a spin increment's d[:, 3:] (a strided view)
    d = np.random.default_rng(0).standard_normal((4, 6)) * 0.1
    assembly.nodal_rotations(np.ascontiguousarray(d[:, 3:]))
    assembly.nodal_rotations(d[:, 3:])
    kernels = {
        "_normalwash_influence": biot_savart._normalwash_influence,
        "_velocity_influence": biot_savart._velocity_influence,
        "_ring_runs": biot_savart._ring_runs,
        "crv_to_rot_kernel": element_kernels.crv_to_rot_kernel,
    }
    for name, f in kernels.items():
        print(name, len(f.signatures))
    """
)


def test_each_fixed_kernel_is_compiled_for_one_type():
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=600, check=False
    )
    assert run.returncode == 0, run.stderr
    counts = {name: int(n) for name, n in (line.split() for line in run.stdout.splitlines())}
    # _ring_runs is compiled inside the influence kernels: none of its own when they load from
    # the cache
    assert counts == {**dict.fromkeys(counts, 1), "_ring_runs": min(counts["_ring_runs"], 1)}
    assert len(counts) == 4
