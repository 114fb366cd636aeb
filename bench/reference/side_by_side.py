"""Run islc's offline benchmark and hj_reachability on the same problem, in one run.

    .venv-ref/bin/python bench/reference/side_by_side.py [--grid 31] [--preset high]

The problem is the reference scenario's V1 offline tube (examples/t_intersection.isl): 5-D bicycle,
10 s horizon every 0.2 s (51 samples), target exit2, constraint = the V1 road rules,
reach-avoid with the value post-processor max(min(V, l), g); both solvers in float32.
Prints islc's wall time, JAX's compile and run times (compile measured separately through
ahead-of-time lowering), the ratio, and the sign agreement of V(z, 0).
"""
import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

os.environ.setdefault("JAX_PLATFORMS", "cpu")
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import hj_reachability as hj  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
import problems as P  # noqa: E402

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))


def run_islc(grid, preset, dump, binary=None):
    """islc's offline benchmark: through cargo, or an already built bench binary (e.g. a
    baseline or a portable build, to compare builds in the same run)."""
    args = ["--grid", str(grid), "--preset", preset, "--dump", dump]
    if binary is None:
        subprocess.run(["cargo", "bench", "--bench", "offline", "--no-run"], cwd=ROOT, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        cmd = ["cargo", "bench", "--bench", "offline", "--"] + args
    else:
        cmd = [binary] + args
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    print(out.strip(), flush=True)
    return float(re.search(r"^wall ([0-9.]+) s", out, re.M).group(1)), out


def run_jax(grid_n, preset):
    nde, nv = (5, 5) if grid_n <= 11 else (7, 11)
    prob = P.scenario_v1(grid_n, grid_n, nde, nv)
    grid = P.make_grid(prob["lo"], prob["hi"], prob["n"], 2)
    l = jnp.asarray(prob["target"], dtype=jnp.float32)
    g = jnp.asarray(prob["constraint"], dtype=jnp.float32)
    settings = hj.SolverSettings.with_accuracy(preset, value_postprocessor=lambda t, v: jnp.maximum(jnp.minimum(v, l), g))
    times = jnp.linspace(0.0, -10.0, 51)
    v0 = jnp.maximum(l, g)
    dyn = P.Bicycle5D()
    t0 = time.perf_counter()
    compiled = hj.solve.lower(settings, dyn, grid, times, v0, progress_bar=False).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    vs = compiled(settings, grid, times, v0)
    vs.block_until_ready()
    run_s = time.perf_counter() - t0
    return compile_s, run_s, np.asarray(vs[-1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", type=int, default=31)
    ap.add_argument("--preset", default="high")
    ap.add_argument("--islc-bench", metavar="BENCH_BINARY",
                    help="time this built offline bench binary instead of `cargo bench --bench offline`")
    ap.add_argument("--also", action="append", default=[], metavar="BENCH_BINARY",
                    help="another islc offline bench binary to time in the same run (repeatable)")
    args = ap.parse_args()
    others = []
    with tempfile.TemporaryDirectory() as tmp:
        dump = os.path.join(tmp, "islc_v0.npy")
        islc_s, _ = run_islc(args.grid, args.preset, dump, args.islc_bench)
        ours = np.load(dump)
        for b in args.also:
            other_dump = os.path.join(tmp, "other_v0.npy")
            s, _ = run_islc(args.grid, args.preset, other_dump, b)
            same = np.array_equal(np.load(other_dump).view(np.uint32), ours.view(np.uint32))
            others.append((b, s, same))
    # Peak RSS of the benchmark process (the largest waited-for descendant), in KiB on Linux.
    islc_rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"jax {jax.__version__} on {jax.devices()[0].platform}, hj_reachability (float32)", flush=True)
    compile_s, run_s, ref = run_jax(args.grid, args.preset)
    finite = np.isfinite(ref)
    sign = np.mean((ours[finite] <= 0) == (ref[finite] <= 0))
    both_in = np.sum((ours <= 0) & (ref <= 0))
    print(f"islc wall:            {islc_s:.2f} s (peak RSS {islc_rss:.0f} MiB)")
    print(f"jax compile:          {compile_s:.2f} s")
    print(f"jax run:              {run_s:.2f} s")
    print(f"ratio (jax run / islc): {run_s / islc_s:.2f}x  (with compile: {(run_s + compile_s) / islc_s:.2f}x)")
    for b, s, same in others:
        print(f"also {b}: {s:.2f} s, jax run / it {run_s / s:.2f}x, "
              f"V(0) {'bit-identical to' if same else 'DIFFERS from'} the first islc run")
    print(f"sign agreement:       {100 * sign:.4f}% of {finite.sum()} nodes "
          f"(inside: islc {np.sum(ours <= 0)}, jax {np.sum(ref <= 0)}, both {both_in})")
    print(f"max |dV| = {np.max(np.abs(ours[finite] - ref[finite])):.4f} (value range {np.ptp(ref[finite]):.3f})")


if __name__ == "__main__":
    main()
