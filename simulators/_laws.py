"""The collision laws, in one place: what a contact does, from the scene's ``Law`` record.

Both engines' kernels call these numba functions for pair and wall contacts alike (a wall is a
partner of infinite mass at rest, without spin); a kernel holds no law of its own. ``law`` is
``_kernel_parts.Law``: the scene's ``[collisions]`` fields by name, ``None`` where the effect is
absent, so the code of an absent law is compiled away.

Hard disks (event-driven), Walton's rule with the normal restitution of :func:`restitution`::

    impulse(law, nx, ny, gx, gy, meff, mt, soft) -> (dpx, dpy)
        the impulse on the first partner for the unit normal n (from the second to the first)
        and the contact-point relative velocity g (spin terms included); meff the reduced mass,
        mt the tangential one (rough disks); ``soft``: a TC-model collision (elastic, smooth)
    pair_impulse(law, dx, dy, vi, vj, wi, wj, ri, rj, mi, mj, Ii, Ij, soft) -> (dpx, dpy, n x dp)
    wall_impulse(law, nx, ny, vx, vy, w, r, m, I, soft) -> (dpx, dpy, n x dp)
    restitution(law, g) -> e_n of a collision with normal approach speed g: the constant
        ``normal_restitution`` (None: 1), or with ``viscoelastic`` δ the viscoelastic disks'
        e_n(g) = 1 − C1 δ g^{1/5} + C2 δ² g^{2/5} (Brilliantov & Pöschel, *Kinetic Theory of
        Granular Gases*, 2004; C1 = 1.15344, C2 = 0.79826) clipped to [0, 1]

Soft disks (time-step), the linear spring-dashpot with a Cundall–Strack tangential spring::

    normal_force(meff, W2, G, overlap, vn) -> F_n = max(0, meff (W2 δ − G v_n)) (G None: elastic)
    onset_impulse(meff, G, vn, tau, dt, fn) -> the dashpot's impulse correction at a contact's onset
    tangential(nx, ny, gx, gy, xix, xiy, kt, fn, mu, dt) -> (ftx, fty, xix, xiy)

A new law is a field of :class:`granxr.scene.Collisions` (its bounds, its ``kernel_law`` entry
and its effect), its rule here, and its name in the ``law_fields`` of each simulator that
implements it; a simulator that does not declare a field refuses scenes that set it.
"""
import math

import numpy as np
from granxr.simulators import _kernel_parts as KP
from numba import njit

_JIT = KP.JIT

#: the viscoelastic restitution's coefficients (Brilliantov & Pöschel 2004, eq. 6.22)
VISCO_C1 = 1.15344
VISCO_C2 = 0.79826


@njit(inline="always", **_JIT)
def _normal_restitution(en, delta, g):
    if delta is None:
        return KP.value(en, 1.0)
    u = KP.value(delta, 0.0) * max(g, 0.0) ** 0.2
    return min(max(1.0 - VISCO_C1 * u + VISCO_C2 * u * u, 0.0), 1.0)


@njit(inline="always", **_JIT)
def restitution(law, g):
    """e_n of a collision at normal approach speed g ≥ 0 (module docstring)."""
    return _normal_restitution(law.normal_restitution, law.viscoelastic, g)


@njit(**_JIT)
def impulse(law, nx, ny, gx, gy, meff, mt, soft):
    """Walton's impulse (on the first partner) for normal n and contact velocity g; see the
    module docstring. Returns (dpx, dpy)."""
    rough = law.tangential_restitution is not None
    gn = gx * nx + gy * ny
    en = 1.0
    mu = 0.0
    if not soft:
        en = restitution(law, -gn)
        mu = KP.value(law.friction, np.inf)
    beta = KP.value(law.tangential_restitution, -1.0)
    jn = -meff * (1.0 + en) * gn
    dpx = jn * nx
    dpy = jn * ny
    if rough:
        gtx = gx - gn * nx
        gty = gy - gn * ny
        gt = math.sqrt(gtx * gtx + gty * gty)
        f = mt * (1.0 + beta)
        if f * gt <= mu * abs(jn):
            dpx -= f * gtx
            dpy -= f * gty
        elif gt > 0.0:
            s = mu * abs(jn) / gt
            dpx -= s * gtx
            dpy -= s * gty
    return dpx, dpy


@njit(**_JIT)
def pair_impulse(law, dx, dy, vxi, vyi, vxj, vyj, wi, wj, ri, rj, mi, mj, ii_, ij_, soft):
    """Impulse (dpx, dpy) on i and torque factor (n x dp)_z of a pair collision at contact;
    (dx, dy) = r_i - r_j (minimum image).  Scalars only (no array reference counting)."""
    d = math.sqrt(dx * dx + dy * dy)
    nx = dx / d
    ny = dy / d
    gx = vxi - vxj
    gy = vyi - vyj
    meff = mi * mj / (mi + mj)
    mt = 0.0
    if law.tangential_restitution is not None:
        s = ri * wi + rj * wj
        gx += s * ny
        gy -= s * nx
        mt = 1.0 / (1.0 / mi + 1.0 / mj + ri * ri / ii_ + rj * rj / ij_)
    dpx, dpy = impulse(law, nx, ny, gx, gy, meff, mt, soft)
    return dpx, dpy, nx * dpy - ny * dpx


@njit(**_JIT)
def wall_impulse(law, nx, ny, vx, vy, w, r, m, inertia, soft):
    """Impulse (dpx, dpy) and torque factor (n x dp)_z of a disk (velocity v, spin w) hitting a
    wall with inward normal n (infinite mass, at rest, no spin)."""
    gx = vx
    gy = vy
    mt = 0.0
    if law.tangential_restitution is not None:
        s = r * w
        gx += s * ny
        gy -= s * nx
        mt = 1.0 / (1.0 / m + r * r / inertia)
    dpx, dpy = impulse(law, nx, ny, gx, gy, m, mt, soft)
    return dpx, dpy, nx * dpy - ny * dpx


@njit(inline="always", **_JIT)
def normal_force(meff, W2, G, overlap, vn):
    """The spring-dashpot's normal force, never attractive (G None: the elastic spring)."""
    fn = meff * W2 * overlap
    if G is not None:
        fn -= meff * KP.value(G, 0.0) * vn
        if fn < 0.0:
            fn = 0.0
    return fn


@njit(inline="always", **_JIT)
def onset_impulse(meff, G, vn, tau, dt, fn):
    """The dashpot force jumps to G v_n at touch: its impulse over the step is G v_n tau instead
    of Verlet's (dt/2) G v_n; the correction, never more than undoing half a step of fn."""
    jn = meff * G * (-vn) * (tau - 0.5 * dt)
    if jn < -fn * 0.5 * dt:
        jn = -fn * 0.5 * dt
    return jn


@njit(**_JIT)
def tangential(nx, ny, gx, gy, xix, xiy, kt, fn, mu, dt):
    """Cundall-Strack spring update (scalars): rotate the spring xi into the tangent plane (keeping
    its length), add the tangential contact-point displacement g_t dt, force -k_t xi capped at
    mu fn (mu < 0: no cap; the spring is then shortened to the cap).  Returns (ftx, fty, xix, xiy)."""
    xn = xix * nx + xiy * ny
    old2 = xix * xix + xiy * xiy
    xix -= xn * nx
    xiy -= xn * ny
    new2 = xix * xix + xiy * xiy
    if new2 > 0.0:
        f = math.sqrt(old2 / new2)
        xix *= f
        xiy *= f
    gn = gx * nx + gy * ny
    xix += (gx - gn * nx) * dt
    xiy += (gy - gn * ny) * dt
    ftx = -kt * xix
    fty = -kt * xiy
    if mu >= 0.0:
        fmax = mu * fn
        ft2 = ftx * ftx + fty * fty
        if ft2 > fmax * fmax:
            s = fmax / math.sqrt(ft2)
            ftx *= s
            fty *= s
            if kt > 0.0:
                xix = -ftx / kt
                xiy = -fty / kt
    return ftx, fty, xix, xiy
