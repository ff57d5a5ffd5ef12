"""What float32 lanes would buy: the sensing's two passes over the neighbours and the reservoir
network's layers in float64 × 4 lanes against float32 × 8, alternating in one process
(benchmarks/NOTES.md, "Float32 lanes, measured").

    python benchmarks/bench_float32.py [--rounds 7] [--robots 20,50]

The kernel is float64 (its bits are the golden test's). This asks, before anything is built, how
much the one option left to the laned kernel would pay where it costs most:

- `sensing`: `lanes.sense_lanes`'s two j-passes (φ's sums and the rare-lane marks; the nearest
  neighbour per quadrant), ≈ 42 of the ≈ 60 ns per robot and lane of the sensing; the quadrant
  rules are `lanes._offers` and `lanes._nearer` themselves;
- `network`: the reservoir's two ReLU layers (`reservoir._relu_layer` itself), one network per
  robot as in the fixed split, ≈ 15 of `reservoir.act_lanes`' ≈ 38 ns; the output sums (a tenth
  of the layers' arithmetic) and the two tanh (≈ 11 ns) are left out: float32 tanh would be new
  code (`hetswarm.fmath` is float64's).

The float32 intrinsics are `hetswarm.simd` retyped (<8 x float>, masks of <8 x i32>), written to a
temporary folder, and each part is compiled against either. Printed as JSON: per part and swarm
size the median ns per robot and lane of each and their ratio, and the packed compares, blends and
multiplies of each compiled loop (…pd against …ps: both really vectorised).
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import math
import re
import statistics
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
from numba import njit

from hetswarm import simd as simd64
from hetswarm.sim import lanes

# hetswarm.simd → float32 × 8: the text substitutions, each of which must apply
RETYPE = (
    (r"^WIDTH = 4\b", "WIDTH = 8"),
    (r"ir\.DoubleType\(\)", "ir.FloatType()"),
    (r"_MT = ir\.VectorType\(ir\.IntType\(64\), WIDTH\)", "_MT = ir.VectorType(ir.IntType(32), WIDTH)"),
    (r"f64", "f32"),
    (r"types\.float64", "types.float32"),
    (r"IntType\(64 \* WIDTH\)", "IntType(32 * WIDTH)"),
    (r"cache=True", "cache=False"),
)
NAMES = "load store splat sub add mul div lt gt ge eq select either both negate neg sqrt".split()


def simd32(folder: Path):
    text = inspect.getsource(simd64)
    for pattern, new in RETYPE:
        text, count = re.subn(pattern, new, text, flags=re.M)
        if not count:
            sys.exit(f"bench_float32: hetswarm.simd no longer has {pattern!r}; update RETYPE")
    path = folder / "simd32.py"
    path.write_text(text, encoding="utf-8")
    spec = importlib.util.spec_from_file_location("simd32", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def compiled(S, functions, source: str):
    """`blocks` of `source`, compiled against S's intrinsics beside the hetswarm `functions` it calls
    (their own source, compiled against S too)."""
    ns = {name: getattr(S, name) for name in NAMES} | {"njit": njit, "math": math}
    for fn in functions:
        exec(textwrap.dedent(inspect.getsource(fn.py_func)).replace("cache=True, ", ""), ns)
    exec(textwrap.dedent(source), ns)
    return ns["blocks"]


def passes(S):
    """sense_lanes's two j-passes on S's vectors; the quadrant rules are lanes.py's own source."""
    return compiled(
        S,
        (lanes._offers, lanes._nearer),
        """
            @njit
            def sense(x, y, h, cos_h, sin_h, out, rng):
                n = x.shape[0]
                surely_in = splat(rng * rng * (1.0 - 1e-6))
                surely_out = splat(rng * rng * (1.0 + 1e-6))
                inf, zero, one = splat(math.inf), splat(0.0), splat(1.0)
                for i in range(n):
                    xi, yi, ci, si = load(x, i), load(y, i), load(cos_h, i), load(sin_h, i)
                    bq0 = bq1 = bq2 = bq3 = inf
                    bh0 = bh1 = bh2 = bh3 = zero
                    sum_c, sum_s, seen, rare = ci, si, zero, zero
                    for j in range(n):
                        if j != i:
                            dx, dy = sub(load(x, j), xi), sub(load(y, j), yi)
                            q2 = add(mul(dx, dx), mul(dy, dy))
                            inside = negate(ge(q2, surely_in))
                            near = either(both(ge(q2, surely_in), lt(q2, surely_out)), eq(q2, zero))
                            rare = select(near, one, rare)
                            seen = select(inside, add(seen, one), seen)
                            sum_c = select(inside, add(sum_c, load(cos_h, j)), sum_c)
                            sum_s = select(inside, add(sum_s, load(sin_h, j)), sum_s)
                    for j in range(n):
                        if j != i:
                            dx, dy = sub(load(x, j), xi), sub(load(y, j), yi)
                            q2 = add(mul(dx, dx), mul(dy, dy))
                            offer = select(ge(q2, surely_in), inf, q2)
                            fx, fy = add(mul(dx, ci), mul(dy, si)), sub(mul(dy, ci), mul(dx, si))
                            c0, c1, c2, c3 = _offers(fx, fy, offer, inf, zero)
                            hj = load(h, j)
                            bq0, bh0 = _nearer(c0, hj, bq0, bh0)
                            bq1, bh1 = _nearer(c1, hj, bq1, bh1)
                            bq2, bh2 = _nearer(c2, hj, bq2, bh2)
                            bq3, bh3 = _nearer(c3, hj, bq3, bh3)
                    store(out, 0, add(add(bq0, bq1), add(bq2, bq3)))
                    store(out, 1, add(add(bh0, bh1), add(bh2, bh3)))
                    store(out, 2, div(sqrt(add(mul(sum_c, sum_c), mul(sum_s, sum_s))), add(seen, one)))
                    store(out, 3, rare)

            @njit
            def blocks(x, y, h, cos_h, sin_h, out, rng, reps):
                for _ in range(reps):
                    for b in range(x.shape[0]):
                        sense(x[b], y[b], h[b], cos_h[b], sin_h[b], out, rng)
        """,
    )


def network(S):
    """The reservoir's two layers for every robot of every block, on S's vectors."""
    from hetswarm.model.controllers import reservoir

    return compiled(
        S,
        (reservoir._relu_layer,),
        """
        @njit
        def blocks(w1t, w2t, inputs, hid1, hid2, reps):
            for _ in range(reps):
                for b in range(inputs.shape[0]):
                    for i in range(inputs.shape[1]):
                        _relu_layer(w1t, inputs[b, i], hid1)
                        _relu_layer(w2t, hid1, hid2)
        """,
    )


def network_data(n: int, width: int, dtype, episodes: int = 256, hidden: int = 9):
    """A reservoir (W_1, W_2 of §5) and every robot's inputs, as `network`'s arrays."""
    rng = np.random.Generator(np.random.PCG64(n))
    w1t, w2t = rng.uniform(-1.0, 1.0, (2, hidden, hidden))
    inputs = rng.uniform(-1.0, 1.0, (episodes // width, n, hidden, width))
    return [a.astype(dtype) for a in (w1t, w2t, inputs, np.zeros((hidden, width)), np.zeros((hidden, width)))]


def swarm(n: int, width: int, dtype, episodes: int = 256):
    """`episodes` episodes of n robots scattered over a 10 m square, as (blocks, n, width) arrays."""
    rng = np.random.Generator(np.random.PCG64(n))
    shape = (episodes // width, n, width)
    x, y = rng.uniform(0.0, 10.0, shape), rng.uniform(0.0, 10.0, shape)
    h = rng.uniform(-math.pi, math.pi, shape)
    return [a.astype(dtype) for a in (x, y, h, np.cos(h), np.sin(h))] + [np.zeros((4, width), dtype)]


def packed(fn, suffix: str) -> dict[str, int]:
    """How many packed compares, blends and multiplies of `suffix` (pd, ps) the compiled loop has."""
    asm = "\n".join(fn.inspect_asm().values())
    return {f"{op}*{suffix}": len(re.findall(rf"\b{op}\w*{suffix}\b", asm)) for op in ("vcmp", "vblendv", "vmul")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--robots", default="20,50")
    parser.add_argument("--reps", type=int, default=50, help="sweeps over the episodes per timed call")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        simds = {"float64x4": (simd64, 4, np.float64), "float32x8": (simd32(Path(folder)), 8, np.float32)}
        parts = {"sensing": (passes, swarm, (2.0,)), "network": (network, network_data, ())}
        for part, (build, make_data, extra) in parts.items():
            kinds = {name: (build(S), width, dtype) for name, (S, width, dtype) in simds.items()}
            for n in (int(v) for v in args.robots.split(",")):
                data = {name: [*make_data(n, width, dtype), *extra] for name, (_, width, dtype) in kinds.items()}
                times = {name: [] for name in kinds}
                for name, (fn, _, _) in kinds.items():
                    fn(*data[name], 1)  # compile
                for r in range(args.rounds):
                    for name in kinds if r % 2 == 0 else reversed(kinds):
                        fn = kinds[name][0]
                        start = time.perf_counter()
                        fn(*data[name], args.reps)
                        times[name].append((time.perf_counter() - start) / (args.reps * 256 * n) * 1e9)
                med = {name: statistics.median(t) for name, t in times.items()}
                print(
                    json.dumps(
                        {
                            "part": part,
                            "robots": n,
                            "ns_per_robot_lane": {name: round(v, 2) for name, v in med.items()},
                            "float64_over_float32": round(med["float64x4"] / med["float32x8"], 2),
                            "packed": {
                                "float64x4": packed(kinds["float64x4"][0], "pd"),
                                "float32x8": packed(kinds["float32x8"][0], "ps"),
                            },
                        }
                    ),
                    flush=True,
                )


if __name__ == "__main__":
    main()
