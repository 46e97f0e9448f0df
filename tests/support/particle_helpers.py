"""Shared helpers of the particle tests: a stage from arrays, and a serial reference.

The reference is the textbook event-driven algorithm, independent of the
device code: all particles share one clock, the globally earliest event
(pair or wall, over all pairs) is found by brute force, everyone moves to
it, it is resolved, repeat.  Its impulse is solved from the model's defining
conditions (restitution of the contact velocity, Coulomb bound), not from the
closed form the kernel uses.
"""
from __future__ import annotations

import numpy as np
import warp as wp

from warpvofdp.scene.particles import (CollisionNumerics, CollisionParameters, ExplicitParticles, ParticleSet,
                                      Species)
from warpvofdp.stages.particles import ParticleStage
from warpvofdp.scene import Domain


def make_stage(x, v, w=None, diameter=1e-3, density=2500.0, box=(0.02, 0.02, 0.02), pp=(1.0, 0.0, 0.0),
               pw=(1.0, 0.0, 0.0), gravity=(0.0, 0.0, 0.0), dt=1e-3, fixed=False, species=0, species_list=None,
               **numerics) -> ParticleStage:
    species_list = species_list or (Species(diameter, density),)
    ps = ParticleSet(species=species_list,
                     groups=(ExplicitParticles(positions=np.asarray(x, float), velocities=np.asarray(v, float),
                                               angular_velocities=None if w is None else np.asarray(w, float),
                                               fixed=fixed, species=species),),
                     collisions=CollisionParameters(*pp), wall_collisions=CollisionParameters(*pw),
                     numerics=CollisionNumerics(**numerics))
    dom = Domain(lengths=tuple(box), cells=(4, 4, 4))
    dt_arr = wp.array([dt], dtype=wp.float64, device="cpu")
    return ParticleStage.standalone(ps, dom, gravity, dt_arr, "cpu")


def run(stage: ParticleStage, steps: int = 1) -> list[dict]:
    out = []
    for _ in range(steps):
        stage.step()
        out.append(stage.last_step())
    return out


# ------------------------------------------------------------------ reference model
def reference_impulse(g, n, ma, mb, ra, rb, e, beta, mu, elastic_below=0.0):
    """Impulse on a (on b: minus it): solve K J = g' - g for the sticking target
    g' = -e g_n n - beta g_t (K the contact-velocity response of unit impulse),
    keep it if |J_t| <= mu |J_n|, else slide with |J_t| = mu |J_n| against g_t.
    ma, mb may be inf (wall or fixed particle); then its terms vanish."""
    g, n = np.asarray(g, float), np.asarray(n, float)
    inv = lambda m: 0.0 if np.isinf(m) else 1.0 / m  # noqa: E731
    rot = lambda m, r: 0.0 if np.isinf(m) else r * r / (m * (2.0 * r) ** 2 / 10.0)  # noqa: E731
    gn = g @ n
    if gn < elastic_below:
        e = 1.0
    gt = g - gn * n
    P = np.outer(n, n)
    K = (inv(ma) + inv(mb)) * np.eye(3) + (rot(ma, ra) + rot(mb, rb)) * (np.eye(3) - P)
    target = -e * gn * n - beta * gt
    J = np.linalg.solve(K, target - g)
    jn = J @ n
    jt = J - jn * n
    if np.linalg.norm(jt) > mu * abs(jn) * (1 + 1e-12):
        jn = -(1.0 + e) * gn / (inv(ma) + inv(mb))
        slip = np.linalg.norm(gt)
        J = jn * n - (mu * abs(jn) * gt / slip if slip > 0 else 0.0)
    return J


def reference_collide(xa, va, wa, ma, ra, xb, vb, wb, mb, rb, e, beta, mu, elastic_below=0.0):
    """Post-collision (va, wa, vb, wb) of two spheres at contact; b may have mb = inf."""
    n = (xb - xa) / np.linalg.norm(xb - xa)
    g = (va - vb) + np.cross(ra * wa + rb * wb, n)
    if g @ n <= 0:
        return va, wa, vb, wb
    J = reference_impulse(g, n, ma, mb, ra, rb, e, beta, mu, elastic_below)
    Ia = ma * (2 * ra) ** 2 / 10.0
    va2 = va + J / ma
    wa2 = wa + ra / Ia * np.cross(n, J)
    if np.isinf(mb):
        return va2, wa2, vb, wb
    Ib = mb * (2 * rb) ** 2 / 10.0
    return va2, wa2, vb - J / mb, wb + rb / Ib * np.cross(n, J)


def reference_steps(x, v, w, r, m, lo, hi, dt, steps, pp, pw, gravity=(0.0, 0.0, 0.0), elastic_below=0.0):
    """Serial event-driven reference: returns (x, v, w, events per step).

    All pairs and walls are searched for the earliest event (vectorised, O(n^2) per event),
    everyone moves to it, it is resolved, repeat; ties go to the first found in (pairs by
    index, then walls) order, which never matters for the random states of the tests."""
    x, v, w = (np.array(a, dtype=float) for a in (x, v, w))
    r, m = np.asarray(r, float), np.asarray(m, float)
    lo, hi, g = np.asarray(lo, float), np.asarray(hi, float), np.asarray(gravity, float)
    n = len(x)
    I, J = np.triu_indices(n, 1)
    sigma = r[I] + r[J]
    counts = []
    for _ in range(steps):
        v = v + g * dt
        t = 0.0
        count = 0
        while True:
            dx, dv = x[I] - x[J], v[I] - v[J]
            b = np.einsum("ij,ij->i", dx, dv)
            c = np.einsum("ij,ij->i", dx, dx) - sigma ** 2
            a2 = np.einsum("ij,ij->i", dv, dv)
            disc = b * b - a2 * c
            ok = (b < 0) & (disc >= 0)
            s_pair = np.full(len(I), np.inf)
            s_pair[ok] = np.where(c[ok] <= 0, 0.0, c[ok] / (-b[ok] + np.sqrt(np.maximum(disc[ok], 0.0))))
            with np.errstate(divide="ignore", invalid="ignore"):
                s_lo = np.where(v < 0, np.maximum(x - r[:, None] - lo, 0.0) / -v, np.inf)
                s_hi = np.where(v > 0, np.maximum(hi - r[:, None] - x, 0.0) / v, np.inf)
            walls = np.stack([s_lo, s_hi], axis=2).reshape(n, 6)   # side = 2 axis + (0 lo, 1 hi)
            kp = int(np.argmin(s_pair)) if len(I) else 0
            kw = int(np.argmin(walls))
            best_pair = s_pair[kp] if len(I) else np.inf
            best_wall = walls.flat[kw]
            best = min(best_pair, best_wall)
            if not np.isfinite(best) or t + best >= dt:
                x = x + v * (dt - t)
                break
            x = x + v * best
            t += best
            count += 1
            if best_pair <= best_wall:
                i, j = I[kp], J[kp]
                v[i], w[i], v[j], w[j] = reference_collide(x[i], v[i], w[i], m[i], r[i], x[j], v[j], w[j], m[j], r[j],
                                                           *pp, elastic_below)
            else:
                i, side = divmod(kw, 6)
                a = side // 2
                wall = x[i].copy()
                wall[a] = lo[a] - r[i] if side % 2 == 0 else hi[a] + r[i]   # mirror "particle" behind the wall
                v[i], w[i], _, _ = reference_collide(x[i], v[i], w[i], m[i], r[i], wall, np.zeros(3), np.zeros(3),
                                                     np.inf, r[i], *pw, elastic_below)
        counts.append(count)
    return x, v, w, counts
