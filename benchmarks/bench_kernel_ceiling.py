"""The per-core ceiling of the vertex-shared Biot-Savart kernels, measured on this CPU.

    python benchmarks/bench_kernel_ceiling.py

Times, in numba on L1-resident arrays, one AVX2 (ymm, 4-double) division, square root and
fused multiply-add, written as explicit <4 x double> LLVM operations (LLVM's cost model for
Zen 3 will not vectorise a loop of divisions alone, so a plain loop would time the scalar
``vdivsd``). From them and the grid kernel's operation count (one division and 19 products a
segment, counted in the assembly of ``_grid_induced_velocity``'s loop; one square root and 3
products a vertex; 0.51 vertex a segment on the 16 x 64 + 160 x 64 lattice of
``bench_kernels.py --lattice-only``) it prints two bounds an evaluation (a point-segment
pair):

- the divider's: divisions and square roots share Zen 3's one divide unit;
- the multiply pipes': two FMA pipes of 4 lanes.

A loop that overlaps the two perfectly runs at the larger; one that does not, at their sum.
It also times a loop of 8 FMA chains with one division beside them, which tells which of the
two this CPU does. Prints the load; run with NUMBA_NUM_THREADS=1.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

TARGET = 1.5e9  # evaluations/s on 2 cores (issue 19)
PRODUCTS_A_SEGMENT = 19  # vmulpd + vfmadd in the velocity sweep's assembly, and one vcmppd
# (the core flag; the two blends of the select form gone)
PRODUCTS_A_VERTEX = 3  # |r|^2
VERTICES_A_SEGMENT = 11570 / 22832  # bench_kernels.py --lattice-only: grids' vertices / n_plain
LANES = 4  # doubles in a ymm register
UNROLL = 12  # independent ops an iteration (of 4 vectors): throughput, not latency


def _sqrt4(module: ir.Module, v4: ir.VectorType) -> ir.Function:
    try:
        return module.get_global("llvm.sqrt.v4f64")
    except KeyError:
        return ir.Function(module, ir.FunctionType(v4, [v4]), name="llvm.sqrt.v4f64")


def _fma4(module: ir.Module, v4: ir.VectorType) -> ir.Function:
    try:
        return module.get_global("llvm.fma.v4f64")
    except KeyError:
        return ir.Function(module, ir.FunctionType(v4, [v4, v4, v4]), name="llvm.fma.v4f64")


def _vector_loop(op: str):
    """An intrinsic: acc_u += a[k] op b[k] over <4 x double> k < n4, UNROLL accumulators."""

    @intrinsic
    def loop(typingctx, a, b, n4):
        def codegen(context, builder, signature, args):
            aa, bb, nn = args
            v4 = ir.VectorType(ir.DoubleType(), LANES)
            pa = builder.bitcast(context.make_array(signature.args[0])(context, builder, aa).data,
                                 v4.as_pointer())  # fmt: skip
            pb = builder.bitcast(context.make_array(signature.args[1])(context, builder, bb).data,
                                 v4.as_pointer())  # fmt: skip
            acc = [builder.alloca(v4) for _ in range(UNROLL)]
            for x in acc:
                builder.store(ir.Constant(v4, [0.0] * LANES), x)
            i = builder.alloca(nn.type)
            builder.store(ir.Constant(nn.type, 0), i)
            cond, body, end = (builder.append_basic_block(s) for s in ("cond", "body", "end"))
            builder.branch(cond)
            builder.position_at_end(cond)
            iv = builder.load(i)
            builder.cbranch(builder.icmp_signed("<", iv, nn), body, end)
            builder.position_at_end(body)
            ks = [builder.add(iv, ir.Constant(nn.type, u)) for u in range(4)]
            xs = [builder.load(builder.gep(pa, [k]), align=8) for k in ks]
            ys = [builder.load(builder.gep(pb, [k]), align=8) for k in ks]
            c999 = ir.Constant(v4, [0.999] * LANES)
            for u in range(UNROLL):  # each loaded vector used UNROLL / 4 times
                x, y = xs[u % 4], ys[u % 4]
                if op == "mix" and u == 8:  # the FMA loop's 8 chains and one division beside
                    r = builder.fdiv(builder.fadd(x, c999), y)
                    builder.store(builder.fadd(builder.load(acc[u]), r), acc[u])
                    continue
                if op in ("fma", "mix"):  # acc = acc * 0.999 + x: 8 chains of 4-cycle FMAs fill
                    if u < 8:  # 2 pipes, no spill (8 + 4 + 1 registers of 16)
                        z = builder.call(_fma4(builder.module, v4),
                                         [builder.load(acc[u]), c999, x])  # fmt: skip
                        builder.store(z, acc[u])
                    continue
                if u >= 4:  # distinct operands: no common subexpression (one add, other pipes)
                    x = builder.fadd(x, ir.Constant(v4, [0.125 * u] * LANES))
                    y = builder.fadd(y, ir.Constant(v4, [0.0625 * u] * LANES))
                if op == "div":
                    r = builder.fdiv(x, y)
                else:
                    r = builder.call(_sqrt4(builder.module, v4), [x])
                builder.store(builder.fadd(builder.load(acc[u]), r), acc[u])
            builder.store(builder.add(iv, ir.Constant(nn.type, 4)), i)
            builder.branch(cond)
            builder.position_at_end(end)
            tot = builder.load(acc[0])
            for x in acc[1:]:
                tot = builder.fadd(tot, builder.load(x))
            s = builder.extract_element(tot, ir.Constant(ir.IntType(32), 0))
            for e in range(1, LANES):
                s = builder.fadd(s, builder.extract_element(tot, ir.Constant(ir.IntType(32), e)))
            return s

        return types.float64(a, b, n4), codegen

    return loop


def _repeated(loop):
    """A compiled loop running ``loop`` over the arrays ``rep`` times (its sum kept live)."""

    @njit
    def run(a, b, rep):
        s = 0.0
        for _ in range(rep):
            s += loop(a, b, a.shape[0] // LANES)
        return s

    return run


_run_div, _run_sqrt, _run_fma, _run_mix = (
    _repeated(_vector_loop(op)) for op in ("div", "sqrt", "fma", "mix")
)


def per_element_ns(fn, a, b, rep=20000) -> float:
    """Best of 5 CPU times of ``rep`` passes, in ns an operation on one double (the loop does
    UNROLL vector operations per 4 vectors of input: UNROLL / 4 an element)."""
    fn(a, b, 1)
    best = np.inf
    for _ in range(5):
        c = time.process_time()
        fn(a, b, rep)
        best = min(best, time.process_time() - c)
    return best / (rep * len(a)) * 1e9 / ((8 if fn in (_run_fma, _run_mix) else UNROLL) / 4)


def main() -> None:
    model = "?"
    try:
        with open("/proc/cpuinfo") as f:
            model = next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        pass
    print(f"{platform.machine()} {model}, load {os.getloadavg()[0]:.2f}")
    rng = np.random.default_rng(0)
    a, b = rng.random(1024) + 1.0, 0.5 * rng.random(1024) + 0.25
    ref = sum(((a + 0.125 * u * (u >= 4)) / (b + 0.0625 * u * (u >= 4))).reshape(-1, 4, 4)
              [:, u % 4].sum() for u in range(UNROLL))  # fmt: skip
    assert np.isclose(_run_div(a, b, 1), ref)
    div, sqrt, fma = (per_element_ns(f, a, b) for f in (_run_div, _run_sqrt, _run_fma))
    print(f"  ymm division    {div:.3f} ns a double ({LANES * div:.2f} ns a vdivpd)")
    print(f"  ymm square root {sqrt:.3f} ns a double ({LANES * sqrt:.2f} ns a vsqrtpd)")
    print(f"  ymm FMA         {fma:.3f} ns a double-FMA (both pipes)")
    mix = per_element_ns(_run_mix, a, b)  # a double-FMA: one vdivpd beside every 8 vfmadd
    share = LANES * div / (8 * LANES)  # the vdivpd's time a double-FMA
    alone, after = max(fma, share), fma + share
    hidden = (after - mix) / (after - alone)
    print(f"  8 FMA + 1 vdivpd a loop: {mix:.3f} ns a double-FMA (overlapped {alone:.3f}, in "
          f"sequence {after:.3f}): {hidden:.0%} of the shorter hidden")  # fmt: skip
    divider = div + VERTICES_A_SEGMENT * sqrt
    products = fma * (PRODUCTS_A_SEGMENT + VERTICES_A_SEGMENT * PRODUCTS_A_VERTEX)
    for name, ns in (("divider bound", divider), ("multiply-pipe bound", products),
                     ("no overlap (sum)", divider + products)):  # fmt: skip
        rate = 1e9 / ns
        print(
            f"  {name:20s} {ns:.3f} ns an evaluation: {rate:.3g} /s a core, "
            f"{2 * rate:.3g} /s on 2 cores; target {TARGET:.2g}: ratio {2 * rate / TARGET:.2f}"
        )


if __name__ == "__main__":
    main()
