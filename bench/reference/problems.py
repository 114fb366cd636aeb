"""Problem definitions shared by make_fixtures.py and side_by_side.py.

Every implicit surface here is written with the same formulas as islc's `hj::surface`
(box: max over faces of max(lo - x, x - hi); ball: Euclidean distance minus radius; angle
interval: angular distance to the arc centre minus half the width), so both solvers start
from the same arrays.
"""
import numpy as np
import jax.numpy as jnp
import hj_reachability as hj

WHEELBASE = 0.32


class Bicycle5D(hj.ControlAndDisturbanceAffineDynamics):
    """z = (x, y, theta, delta, v); x' = v cos th, y' = v sin th, th' = v tan(delta)/L,
    delta' = s, v' = a; s in [-pi, pi], a in [-0.5, 0.5]."""

    def __init__(self):
        super().__init__("min", "max",
                         hj.sets.Box(jnp.array([-np.pi, -0.5]), jnp.array([np.pi, 0.5])),
                         hj.sets.Box(jnp.zeros(1), jnp.zeros(1)))

    def open_loop_dynamics(self, state, time):
        x, y, th, de, v = state
        return jnp.array([v * jnp.cos(th), v * jnp.sin(th), v * jnp.tan(de) / WHEELBASE, 0.0, 0.0])

    def control_jacobian(self, state, time):
        return jnp.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])

    def disturbance_jacobian(self, state, time):
        return jnp.zeros((5, 1))


class Dubins3D(hj.ControlAndDisturbanceAffineDynamics):
    """z = (x, y, theta); x' = cos th, y' = sin th, th' = u + w; u in [-1, 0.8] (asymmetric on
    purpose), w in [-0.25, 0.25] (maximizing)."""

    def __init__(self):
        super().__init__("min", "max", hj.sets.Box(jnp.array([-1.0]), jnp.array([0.8])),
                         hj.sets.Box(jnp.array([-0.25]), jnp.array([0.25])))

    def open_loop_dynamics(self, state, time):
        x, y, th = state
        return jnp.array([jnp.cos(th), jnp.sin(th), 0.0])

    def control_jacobian(self, state, time):
        return jnp.array([[0.0], [0.0], [1.0]])

    def disturbance_jacobian(self, state, time):
        return jnp.array([[0.0], [0.0], [1.0]])


def axes_coords(lo, hi, n, periodic):
    """Node coordinates in float64 as islc computes them (periodic: endpoint excluded)."""
    out = []
    for l, h, k, p in zip(lo, hi, n, periodic):
        step = (h - l) / (k if p else k - 1)
        out.append(l + step * np.arange(k, dtype=np.float64))
    return out


def mesh(coords):
    return np.meshgrid(*coords, indexing="ij")


def box(z, axes, lo, hi):
    return np.max(np.stack([np.maximum(l - z[a], z[a] - h) for a, l, h in zip(axes, lo, hi)]), axis=0)


def interval(x, lo, hi):
    a = lo - x if np.isfinite(lo) else np.full_like(x, -np.inf)
    b = x - hi if np.isfinite(hi) else np.full_like(x, -np.inf)
    return np.maximum(a, b)


def angle_interval(th, lo, hi, period=2 * np.pi):
    width = np.mod(hi - lo, period)
    centre = lo + width / 2
    d = np.mod(th - centre + period / 2, period) - period / 2
    return np.abs(d) - width / 2


def make_grid(lo, hi, n, periodic_dims):
    return hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(np.array(lo), np.array(hi)), tuple(n), periodic_dims=periodic_dims)


def scenario_v1(n_xy=31, n_th=31, n_de=7, n_v=11):
    """The V1 offline problem of examples/t_intersection.isl: target exit2, constraint
    (east arm westbound lane) or (stem southbound lane) or (crossing box)."""
    lo = [-1.2, -1.2, -np.pi, -np.pi / 5, 0.0]
    hi = [1.2, 1.2, np.pi, np.pi / 5, 1.0]
    n = [n_xy, n_xy, n_th, n_de, n_v]
    per = [False, False, True, False, False]
    coords = axes_coords(lo, hi, n, per)
    x, y, th, de, v = mesh(coords)
    z = [x, y, th, de, v]
    target = box(z, [0, 1], [-0.4, -1.0], [-0.1, -0.7])
    pi = np.pi
    west = angle_interval(th, 4 * pi / 5, -4 * pi / 5)
    south = angle_interval(th, -pi / 2 - pi / 5, -pi / 2 + pi / 5)
    # east arm westbound: x >= 0, 0.6 <= y <= 1.1 (westbound half), v >= 0.4, heading west
    east_wb = np.maximum.reduce([interval(x, 0.0, np.inf), interval(y, 0.6, 1.1), interval(v, 0.4, np.inf), west])
    # stem southbound: -0.5 <= x <= 0 (southbound half), y <= 0.5, v >= 0.4, heading south
    stem_sb = np.maximum.reduce([interval(x, -0.5, 0.0), interval(y, -np.inf, 0.5), interval(v, 0.4, np.inf), south])
    # crossing box: x in [-0.5, 0.5], y in [0.2, 1.1], v >= 0.7
    cross = np.maximum.reduce([interval(x, -0.5, 0.5), interval(y, 0.2, 1.1), interval(v, 0.7, np.inf)])
    allowed = np.minimum.reduce([east_wb, stem_sb, cross])
    constraint = allowed  # > 0 where the rules are violated (outside the allowed set)
    return dict(lo=lo, hi=hi, n=n, periodic=per, target=target, constraint=constraint)
