"""Make islc's reference fixtures with hj_reachability 0.7.0 (float64).

    JAX_ENABLE_X64=1 JAX_PLATFORMS=cpu .venv-ref/bin/python bench/reference/make_fixtures.py

writes tests/fixtures/hj/*.npy (float32 copies of float64 results, to keep them small; the
inputs are rounded to float32 *before* solving so that islc starts from identical arrays):

- upwind_*: left/right derivatives of one 1-D array for each scheme and boundary rule;
- dubins_*: 3-D Dubins car (asymmetric control, a disturbance) backward reachable tube of a
  cylinder, T = 1 s, every 0.25 s, per accuracy preset: V at t = 0;
- bicycle_*: 5-D bicycle on 11x11x11x5x5, reach-avoid with a box target and a box obstacle,
  T = 2 s, every 0.2 s, per preset: V at t = 0 and t = 1 s.
"""
import os
import sys

import numpy as np

os.environ.setdefault("JAX_PLATFORMS", "cpu")
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import hj_reachability as hj  # noqa: E402
from hj_reachability import boundary_conditions as bc  # noqa: E402
from hj_reachability.finite_differences import upwind_first  # noqa: E402

sys.path.insert(0, os.path.dirname(__file__))
import problems as P  # noqa: E402

OUT = os.path.join(os.path.dirname(__file__), "..", "..", "tests", "fixtures", "hj")
PRESETS = ["low", "medium", "high", "very_high"]


def save(name, a):
    np.save(os.path.join(OUT, name + ".npy"), np.asarray(a, dtype=np.float32))


def f32(a):
    return np.asarray(a, dtype=np.float32).astype(np.float64)


def upwind():
    rng = np.random.default_rng(7)
    x = np.linspace(0, 1, 24)
    v = f32(np.sin(5 * x) + 0.3 * np.abs(x - 0.4) + 0.05 * rng.standard_normal(24) - 0.2)
    v[5] = 0.0  # exercise sign(0) in the ghost rule only at the ends: keep one zero inside too
    v[-1] = 0.0  # sign(0) = 0 at the right end: constant extension
    save("upwind_values", v)
    schemes = {"upwind1": upwind_first.first_order, "eno2": upwind_first.ENO2,
               "weno3": upwind_first.WENO3, "weno5": upwind_first.WENO5}
    for name, s in schemes.items():
        for bname, b in [("extrapolate", bc.extrapolate_away_from_zero), ("periodic", bc.periodic)]:
            l, r = s(jnp.asarray(v), 0.1, b)
            save(f"upwind_{name}_{bname}_left", l)
            save(f"upwind_{name}_{bname}_right", r)


def dubins():
    lo, hi, n, per = [-2.0, -2.0, -np.pi], [2.0, 2.0, np.pi], [31, 31, 25], [False, False, True]
    coords = P.axes_coords(lo, hi, n, per)
    x, y, th = P.mesh(coords)
    target = f32(np.sqrt(x**2 + y**2) - 0.5)
    save("dubins_target", target)
    grid = P.make_grid(lo, hi, n, 2)
    times = np.linspace(0.0, -1.0, 5)
    for p in PRESETS:
        s = hj.SolverSettings.with_accuracy(p, hamiltonian_postprocessor=hj.solver.backwards_reachable_tube)
        vs = hj.solve(s, P.Dubins3D(), grid, times, jnp.asarray(target), progress_bar=False)
        save(f"dubins_{p}_t0", vs[-1])
        print("dubins", p, float(vs[-1].min()), float(vs[-1].max()), flush=True)


def bicycle():
    lo = [-1.2, -1.2, -np.pi, -np.pi / 5, 0.0]
    hi = [1.2, 1.2, np.pi, np.pi / 5, 1.0]
    n = [11, 11, 11, 5, 5]
    per = [False, False, True, False, False]
    coords = P.axes_coords(lo, hi, n, per)
    z = P.mesh(coords)
    target = f32(P.box(z, [0, 1, 4], [-0.5, -1.0, 0.0], [0.1, -0.5, 1.0]))
    constraint = f32(-P.box(z, [0, 1], [-0.3, -0.3], [0.3, 0.3]))  # obstacle: the centre square
    save("bicycle_target", target)
    save("bicycle_constraint", constraint)
    grid = P.make_grid(lo, hi, n, 2)
    l, g = jnp.asarray(target), jnp.asarray(constraint)
    times = np.linspace(0.0, -2.0, 11)
    for p in PRESETS:
        s = hj.SolverSettings.with_accuracy(p, value_postprocessor=lambda t, v: jnp.maximum(jnp.minimum(v, l), g))
        vs = hj.solve(s, P.Bicycle5D(), grid, times, jnp.maximum(l, g), progress_bar=False)
        save(f"bicycle_{p}_t0", vs[-1])
        save(f"bicycle_{p}_t1", vs[5])
        print("bicycle", p, float(vs[-1].min()), float(vs[-1].max()), flush=True)


def count_steps():
    """Count full steps of the bicycle over 10 s, 51 samples, on the 11x11x11x5x5 grid."""
    lo = [-1.2, -1.2, -np.pi, -np.pi / 5, 0.0]
    hi = [1.2, 1.2, np.pi, np.pi / 5, 1.0]
    grid = P.make_grid(lo, hi, [11, 11, 11, 5, 5], 2)
    s = hj.SolverSettings.with_accuracy("low")
    v = jnp.zeros(grid.shape)
    step = jax.jit(lambda t, v, tt: s.time_integrator(s, P.Bicycle5D(), grid, t, v, tt))
    steps, dts = 0, set()
    t = jnp.asarray(0.0)
    for target in np.linspace(0.0, -10.0, 51)[1:]:
        while abs(float(target) - float(t)) > 0:
            t1, v = step(t, v, jnp.asarray(target))
            dts.add(round(float(t - t1), 7))
            t = t1
            steps += 1
    print("bicycle 11x11x11x5x5 low, 10 s / 51 samples: steps", steps, "dts", sorted(dts)[-3:], flush=True)


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    what = sys.argv[1:] or ["upwind", "dubins", "bicycle", "count_steps"]
    for w in what:
        globals()[w]()
