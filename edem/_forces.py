"""The contact force law, compiled: the one implementation both the kernels and the readable loop run.

Normal: linear spring–dashpot F_n = max(0, k δ + w c δ̇) (attraction clipped), c = 2ζ√(k m), ζ the damping
ratio whose force-clipped restitution is the target e (:func:`edem._restitution.damping_ratio`).

Second order in dt (``verlet_restitution`` in :mod:`edem._timestep` is this scheme on one degree of freedom).
Velocity Verlet computes the forces of step n+1 after the drift, when only the half-step velocities v_{n+½}
are known; a dashpot on v_{n+½} is off by (dt/2)·a, an O(dt) force error every step, a first-order
restitution. Here the dashpot uses the predicted full-step velocity v_{n+1} ≈ v_{n+½} + (dt/2)(2a_n − a_{n−1})
(each body's; ``predicted``, from the kernels' or the readable loop's force history), whose error is O(dt²):
the force is then O(dt²) off and the local error O(dt³). The dashpot's force jumps from 0 to c·δ̇ where the
contact starts, inside a step: the scheme applies the force of t_{n+1} over [t_{n+1} − dt/2, t_{n+1} + dt/2],
while the true force acts from the start t_{n+1} − τ, an O(dt) impulse error that depends on the phase τ. So a
contact's first step weights the dashpot by w = ½ + min(1, τ/dt), with τ = δ/δ̇ from the depth and the
half-step approach rate (the drift's velocity): the window's share after the start, plus what the window of
step n missed when τ > dt/2. Every other step has w = 1, and the contacts at a run's first force evaluation
too (they act from t = 0). The spring's force starts continuously (a kink only) and the clipped end is
continuous in force, so both leave O(dt²). Measured (``tests/core/test_timestep.py``): the dt family's worst
error over 16 placements of the contact on the step grid (where it starts × the fraction of a step it lasts)
falls as dt², fitted order 2.00 for a circle, 1.99 for an untilted ellipse and 2.05 for an ellipse turning in
its contact; an e = 0.5 circle within 0.05 % of e at the default dt (first order before: −0.6 %). The start's
and the end's errors cancel or add with the fraction of a step the contact lasts, so a single run per dt is
erratic (1.09 for the turning ellipse).

Which mass (``damping_mass = "contact"``, the default): the dashpot is sized with the contact's effective
normal mass m_n = 1/(1/m_i + 1/m_j + (r_i×n)²/I_i + (r_j×n)²/I_j), the frictionless one, whatever the
contact's stick/slip state; the translational reduced mass (``"translational"``) ignores lever arms, as
defined. ``"stick-slip"`` follows the state, from the contact's mobility W (normal, tangential t = (−n_y,
n_x), coupling W_nt = Σ (r×n)(r·n)/I): while the trial tangential force is within the Coulomb cap of the
sticking force, 1/(W_nn − W_nt²/(W_tt + W_nn k_n/k_t)) (:func:`_sticking_mobility`: the frictionless mass
as k_t → 0, the rigid-stick Schur complement 1/(W_nn − W_nt²/W_tt) as k_t → ∞); while it
slides, 1/(W_nn + μσW_nt), σ the friction force's sign along t; the mobility kept ≥ W_nn/4
(:data:`SLIDING_MOBILITY_FLOOR`). At k_t/k_n = 100 it meets rigid stick-and-slip theory within 1 % of v0
(``tests/harness/test_explanations.py``); at the default k_t/k_n = 1 it damps frictional impacts more than the
default mass, and no rigid theory decides between them (docs/physics.md, "Force law").

Where (``wall_point``): a wall contact's force acts, and its velocity is taken, at the body's deepest point in
the wall (``"deepest"``, the default: the seed's contact point) or half the depth back along the normal
(``"mid-overlap"``: YADE's ScGeom contact point, spheres and level sets alike). The two differ by δ/2 in the
friction force's lever arm and in the slip velocity (ω·δ/2); with friction that moves ω⁺ by up to ~2 % at k_n
= 1e7 (``tests/harness/test_explanations.py``). Between two bodies the point is the chord's (or the circles'
overlap's) middle either way.

Tangential: Cundall–Strack spring, F_t = −k_t ξ with ξ the stored tangential displacement, kept in the
tangent plane as the contact turns, grown by the half-step slip velocity × dt (the midpoint rule: second
order), and capped at μ F_n (Coulomb); on slip ξ is reset to the cap. A new contact's ξ grows by the slip
× τ, its age within the step (τ = δ/δ̇ as for the dashpot), not × dt: with dt it depended on where in a step
the contact started, an O(dt) error that stays in the spring (launch_circle's ω⁺ moved 1 % between two
start phases at T_c/67; now < 0.01 %, ``tests/harness/test_explanations.py``; YADE keeps that error).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import hypot, inline, kernel

P_K, P_KT, P_ZETA, P_MU, P_DT, P_GX, P_GY, P_CONTACT_MASS, P_SKIN, P_WALL_SHIFT = range(10)
"""Indices of the law's parameters in ``par`` (the kernels' and the readable loop's)."""
TRANSLATIONAL, CONTACT, STICK_SLIP = 0.0, 1.0, 2.0
"""``par[P_CONTACT_MASS]``: which mass sizes the dashpot (``damping_mass``)."""
SLIDING_MOBILITY_FLOOR = 0.25
"""The stick/slip mass's mobility is at least this × the frictionless W_nn (the mass at most 4 m_n): a
sliding contact's W_nn + μσW_nt falls to 0 at Painlevé's paradox."""
PERSISTENT, NEW = 0, 1
"""A contact at a step: there the step before (or at the run's first force evaluation), or new."""


def parameters(law, zeta: float, dt: float, gravity=(0.0, 0.0), skin: float = 0.0) -> np.ndarray:
    """``par`` for a case's contact law, its damping ratio and dt (gravity and skin for the kernels)."""
    par = np.zeros(10)
    par[[P_K, P_KT, P_ZETA, P_MU, P_DT, P_GX, P_GY, P_SKIN]] = (
        law.stiffness, law.tangential_stiffness, zeta, law.friction, dt, gravity[0], gravity[1], skin)
    par[P_CONTACT_MASS] = {"translational": TRANSLATIONAL, "contact": CONTACT, "stick-slip": STICK_SLIP}[
        law.damping_mass]
    par[P_WALL_SHIFT] = 0.5 if law.wall_point == "mid-overlap" else 0.0
    return par


@inline
def _contact_force(nx, ny, px, py, depth, spring_x, spring_y, mu, par, wall, age, xi, yi, vi, pred_i, inv_mi,
                   inv_ii, xj, yj, vj, pred_j, inv_mj, inv_ij):
    """(fx, fy, ri × f, rj × f, ξx, ξy): the force on body j along +n (on i along −n) of one contact, with
    the new tangential spring ξ (given as ``spring_x``, ``spring_y``; ``xi``, ``yi`` is body i's centre);
    ``wall`` when j is a wall (its state unused), ``age`` PERSISTENT or NEW. ``vi``, ``vj`` are the bodies'
    half-step (vx, vy, ω), ``pred_i``, ``pred_j`` their predicted full-step ones (the dashpot's)."""
    k, kt, zeta, dt = par[P_K], par[P_KT], par[P_ZETA], par[P_DT]
    if wall:  # (px, py) is the body's deepest point, in the wall by ``depth`` along n: "mid-overlap" moves it
        px, py = px - par[P_WALL_SHIFT] * depth * nx, py - par[P_WALL_SHIFT] * depth * ny
    rix, riy = px - xi, py - yi
    cross_i = rix * ny - riy * nx  # r×n
    inv_mass = inv_mi
    arms = cross_i * cross_i * inv_ii  # the lever arms' share of the normal mobility: (r×n)²/I
    vrx, vry = -(vi[0] - vi[2] * riy), -(vi[1] + vi[2] * rix)
    prx, pry = -(pred_i[0] - pred_i[2] * riy), -(pred_i[1] + pred_i[2] * rix)
    rjx = rjy = 0.0
    if not wall:
        rjx, rjy = px - xj, py - yj
        cross_j = rjx * ny - rjy * nx
        inv_mass += inv_mj
        arms += cross_j * cross_j * inv_ij
        vrx, vry = vrx + vj[0] - vj[2] * rjy, vry + vj[1] + vj[2] * rjx
        prx, pry = prx + pred_j[0] - pred_j[2] * rjy, pry + pred_j[1] + pred_j[2] * rjx
    vn = vrx * nx + vry * ny
    approach = -(prx * nx + pry * ny)
    weight, slid = 1.0, dt
    if age == NEW:  # the contact started τ = δ/δ̇ before the step's end (see the module docstring)
        weight = 0.5 + (depth / (-vn * dt) if -vn * dt > depth else 1.0)
        slid = depth / -vn if -vn * dt > depth else dt
    slip_x, slip_y = vrx - vn * nx, vry - vn * ny
    length = hypot(spring_x, spring_y)
    along = spring_x * nx + spring_y * ny
    spring_x, spring_y = spring_x - along * nx, spring_y - along * ny
    turned = hypot(spring_x, spring_y)
    if turned > 0.0:
        spring_x, spring_y = spring_x * (length / turned), spring_y * (length / turned)
    spring_x, spring_y = spring_x + slip_x * slid, spring_y + slip_y * slid
    ftx, fty = -kt * spring_x, -kt * spring_y
    size = hypot(ftx, fty)
    rate = 2.0 * zeta * weight * approach  # times √(k m): the dashpot's force
    mobility = inv_mass + (arms if par[P_CONTACT_MASS] != TRANSLATIONAL else 0.0)  # 1/m of the dashpot's m
    if par[P_CONTACT_MASS] == STICK_SLIP and mu > 0.0:  # (frictionless: nothing sticks, m_n)
        # the tangential mobility (r×t = r·n for t = (−n_y, n_x)) and the coupling W_nt
        along_i = rix * nx + riy * ny
        tangential, coupling = inv_mass + along_i * along_i * inv_ii, cross_i * along_i * inv_ii
        if not wall:
            along_j = rjx * nx + rjy * ny
            tangential += along_j * along_j * inv_ij
            coupling += cross_j * along_j * inv_ij
        frictionless = mobility
        mobility = _sticking_mobility(mobility, tangential, coupling, k, kt)
        if size > mu * max(0.0, k * depth + rate * math.sqrt(k / mobility)):  # it slides: along ft
            mobility = frictionless + mu * (fty * nx - ftx * ny) / size * coupling
        mobility = max(mobility, SLIDING_MOBILITY_FLOOR * frictionless)
    fn = max(0.0, k * depth + rate * math.sqrt(k / mobility))
    cap = mu * fn
    if size > cap:
        if size > 0.0:
            ftx, fty = ftx * (cap / size), fty * (cap / size)
        spring_x, spring_y = -ftx / kt, -fty / kt
    fx, fy = fn * nx + ftx, fn * ny + fty
    return fx, fy, rix * fy - riy * fx, rjx * fy - rjy * fx, spring_x, spring_y


contact_force = kernel(_contact_force.py_func)


@inline
def _sticking_mobility(w_nn, w_tt, w_nt, k, kt):
    """1/m of a sticking contact's dashpot: the tangential degree of freedom eliminated from the contact's
    mobility W (normal, tangential, coupling) as a Schur complement, W_nn − W_nt²/(W_tt + W_nn·k/kt), the
    tangential spring's compliance 1/kt seen over the normal contact's time scale 1/ω² = 1/(k W_nn) adding
    W_nn·k/kt to the tangential mobility. Monotone in kt from the frictionless W_nn (kt → 0) to the
    rigid-stick complement W_nn − W_nt²/W_tt (kt → ∞), and W_nn when nothing couples (W_nt = 0)."""
    return w_nn - w_nt * w_nt / (w_tt + w_nn * k / kt) if kt > 0.0 else w_nn
