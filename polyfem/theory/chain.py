"""Exact equilibrium of the discretised planar chain (any deflection), docs/THEORY.md s. 7, 10.

The discretised filament of N Reissner elements of length l0 with a linear section law
has the energy U = sum_e (l0/2) [EA eps_e^2 + k_sGA gamma_e^2 + EI kappa_e^2]. For free
and grafted ends the map from the nodal DOFs (x, y, psi) to (node 0, psi_0, strains) has
a constant Jacobian, so in equilibrium (density exp(-U/kT), Lebesgue measure on the
DOFs: the flexible, stiff-spring Boltzmann distribution) the strains are independent
Gaussians,

    eps_e ~ N(0, kT/(EA l0)),  gamma_e ~ N(0, kT/(k_sGA l0)),  kappa_e ~ N(0, kT/(EI l0)),

and the chain is rebuilt from node 0: psi_{e+1} = psi_e + l0 kappa_e,
r_{e+1} = r_e + l0 [(1 + eps_e) t(psibar_e) + gamma_e n(psibar_e)], psibar_e the mean of
the element's node rotations. This module depends on nothing in the simulator.

Units: lengths um, stiffnesses EA, k_sGA in pN, EI in pN um^2, kT in pN um.
"""
from __future__ import annotations

import numpy as np

__all__ = ["ChainStrainVariances", "chain_strain_variances", "sample_chain",
           "chain_mean_square_end_to_end", "chain_mean_square_curvature",
           "chain_end_to_end_statistics", "sample_hinged_chain", "weighted_mean",
           "hinged_chain_statistics"]


class ChainStrainVariances(tuple):
    """(var eps, var gamma, var kappa [1/um^2]) per element."""


def chain_strain_variances(element_length, axial_stiffness, shear_stiffness,
                           bending_stiffness, kT):
    """Equilibrium variances of the element strains: kT/(EA l0), kT/(k_sGA l0),
    kT/(EI l0). ``shear_stiffness=None`` or ``inf`` (and likewise axial) means rigid.

    >>> v = chain_strain_variances(0.5, 1e3, 1e2, 2.0, 4e-3)
    >>> [round(float(x), 8) for x in v]
    [8e-06, 8e-05, 0.004]
    """
    l0 = float(element_length)
    def var(k):
        if k is None or not np.isfinite(k):
            return 0.0
        return kT / (float(k) * l0)
    return ChainStrainVariances((var(axial_stiffness), var(shear_stiffness),
                                 var(bending_stiffness)))


def sample_chain(length, elements, axial_stiffness, shear_stiffness, bending_stiffness, kT,
                 size, rng=None):
    """Exact equilibrium samples of the node positions and rotations of the free or
    grafted chain, node 0 at the origin with psi_0 = 0 (the gauge of the free chain).

    Returns x, y, psi arrays of shape (size, elements + 1).
    """
    rng = np.random.default_rng(rng)
    n = int(elements)
    l0 = float(length) / n
    ve, vg, vk = chain_strain_variances(l0, axial_stiffness, shear_stiffness,
                                        bending_stiffness, kT)
    eps = rng.standard_normal((size, n)) * np.sqrt(ve)
    gam = rng.standard_normal((size, n)) * np.sqrt(vg)
    kap = rng.standard_normal((size, n)) * np.sqrt(vk)
    psi = np.concatenate([np.zeros((size, 1)), np.cumsum(l0 * kap, axis=1)], axis=1)
    pbar = 0.5 * (psi[:, 1:] + psi[:, :-1])
    c, s = np.cos(pbar), np.sin(pbar)
    dx = l0 * ((1 + eps) * c - gam * s)
    dy = l0 * ((1 + eps) * s + gam * c)
    zeros = np.zeros((size, 1))
    x = np.concatenate([zeros, np.cumsum(dx, axis=1)], axis=1)
    y = np.concatenate([zeros, np.cumsum(dy, axis=1)], axis=1)
    return x, y, psi


def chain_mean_square_end_to_end(length, elements, axial_stiffness, shear_stiffness,
                                 bending_stiffness, kT):
    """Exact <R^2> (um^2) of the free (or grafted) chain:

        <R^2> = l0^2 [ sum_{e,f} exp(-|e - f|_* l0^2 var_kappa / 2) + N (var_eps + var_gamma) ],

    with |e - f|_* = |e - f| - 1/2 for e != f and 0 for e = f (the variance of
    psibar_e - psibar_f is (|e - f| - 1/2) l0^2 var_kappa).

    >>> float(round(chain_mean_square_end_to_end(1.0, 10, None, None, 1e6, 4e-3), 6))
    1.0
    """
    n = int(elements)
    l0 = float(length) / n
    ve, vg, vk = chain_strain_variances(l0, axial_stiffness, shear_stiffness,
                                        bending_stiffness, kT)
    d = np.arange(1, n)
    cross = 2.0 * np.sum((n - d) * np.exp(-(d - 0.5) * l0 ** 2 * vk / 2.0))
    return l0 ** 2 * (n + cross + n * (ve + vg))


def chain_mean_square_curvature(element_length, bending_stiffness, kT):
    """Exact <kappa_e^2> = kT/(EI l0) (1/um^2) of every element."""
    return kT / (float(bending_stiffness) * float(element_length))


def chain_end_to_end_statistics(length, elements, axial_stiffness, shear_stiffness,
                                bending_stiffness, kT, samples=2_000_000, rng=0,
                                batch=200_000):
    """<R>, Var R and <R^2> of the exact chain by direct sampling (R = |r_N - r_0|),
    with their standard errors: dict of (value, standard_error)."""
    rng = np.random.default_rng(rng)
    rs = []
    left = int(samples)
    while left > 0:
        m = min(batch, left)
        x, y, _ = sample_chain(length, elements, axial_stiffness, shear_stiffness,
                               bending_stiffness, kT, m, rng)
        rs.append(np.hypot(x[:, -1], y[:, -1]))
        left -= m
    r = np.concatenate(rs)
    m = r.size
    r2 = r ** 2
    var = r.var(ddof=1)
    # SE of the sample variance: sqrt((mu4 - var^2)/m)
    mu4 = np.mean((r - r.mean()) ** 4)
    return {"mean": (float(r.mean()), float(r.std(ddof=1) / np.sqrt(m))),
            "variance": (float(var), float(np.sqrt(max(mu4 - var ** 2, 0.0) / m))),
            "mean_square": (float(r2.mean()), float(r2.std(ddof=1) / np.sqrt(m)))}


def sample_hinged_chain(length, elements, axial_stiffness, shear_stiffness, bending_stiffness,
                        kT, size, rng=None):
    """Exact weighted equilibrium samples of the hinged chain (both end nodes held in y,
    x and every rotation free; polyfem's ``hinged`` ends), docs/THEORY.md section 10.6.

    The hinged density is the free one times delta(y_0) delta(y_N). Integrating out y_0
    and the rigid rotation psi_0 of the free chain (its strains stay independent) leaves
    the free strain distribution weighted by sum over the two roots of
    1/|dY/dpsi_0| = 2/R, R = |r_N - r_0|: P_hinged(strains) ~ P_free(strains) / R
    (section 2.2 states the same for the continuum). Each free draw is turned into the
    hinged frame (node 0 at the origin, node N on the x axis, either root with
    probability 1/2) and carries the weight 1/R.

    Returns x, y, psi of shape (size, elements + 1) (um, um, rad) and the weights
    (1/um, not normalised). Expectations are sum(w a)/sum(w) (:func:`weighted_mean`).
    The weights have a log-divergent second moment (P_free(R) ~ R at small R in 2-D), so
    use many draws and the batch spread for the SE where the chain can fold (L >~ 4 lp).
    """
    rng = np.random.default_rng(rng)
    x, y, psi = sample_chain(length, elements, axial_stiffness, shear_stiffness,
                             bending_stiffness, kT, size, rng)
    r = np.hypot(x[:, -1], y[:, -1])
    phi = np.arctan2(y[:, -1], x[:, -1]) + np.pi * rng.integers(0, 2, size)
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    xh, yh = c * x + s * y, -s * x + c * y
    return xh, yh, psi - phi[:, None], 1.0 / r


def weighted_mean(values, weights):
    """Self-normalised weighted mean sum(w a)/sum(w) of the rows of ``values`` and its
    delta-method standard error sqrt(sum w^2 (a - mean)^2)/sum(w)."""
    a = np.asarray(values, float)
    w = np.asarray(weights, float)
    sw = w.sum()
    m = float(np.dot(w, a) / sw)
    return m, float(np.sqrt(np.dot(w ** 2, (a - m) ** 2)) / sw)


def hinged_chain_statistics(length, elements, axial_stiffness, shear_stiffness,
                            bending_stiffness, kT, samples=2_000_000, rng=0,
                            batch=200_000, small_r=0.3):
    """Exact equilibrium of the hinged chain by weighted direct sampling
    (:func:`sample_hinged_chain`): dict of (value, standard error) for

    * ``mean``, ``variance``, ``mean_square``: R = |x_N - x_0| (um, um^2, um^2);
    * ``mean_square_curvature``: <kappa_e^2> averaged over the elements (1/um^2); the
      1/R weight couples it to the shape, so it is not kT/(EI l0) exactly;
    * ``mean_square_midpoint``: <y^2> of the middle node (node N/2, N even; um^2),
      the deflection from the chord.

    The hinged mean of a is <a/R>_free / <1/R>_free. The rare free chains that nearly
    close (R -> 0) carry huge weights (the second moment of 1/R diverges logarithmically
    in 2-D), so the region R < ``small_r`` L is not sampled for the R moments: its
    weight 2 pi int_0^eps f(R) R^j dR comes from the exact end-to-end density f of the
    free chain there (:func:`polyfem.theory.chain_density.free_chain_end_density`,
    docs/THEORY.md section 10.9), and the other observables take that exact stratum
    weight times their weighted mean over the draws inside it. The standard errors are
    delta-method ones of these estimates (the density's extrapolation error added in
    quadrature); ``small_r=0`` gives the plain self-normalised weighted means. Where no
    draw falls inside the region (stiff chains), and for N < 4 (where the density of R
    is singular inside the chain's reach), the plain means are returned.
    """
    rng = np.random.default_rng(rng)
    n = int(elements)
    l0 = float(length) / n
    cols = {k: [] for k in ("r", "k2", "ym2", "w")}
    left = int(samples)
    while left > 0:
        m = min(batch, left)
        x, y, psi, w = sample_hinged_chain(length, n, axial_stiffness, shear_stiffness,
                                           bending_stiffness, kT, m, rng)
        cols["r"].append(np.abs(x[:, -1] - x[:, 0]))
        cols["k2"].append(np.mean((np.diff(psi, axis=1) / l0) ** 2, axis=1))
        cols["ym2"].append(y[:, n // 2] ** 2)
        cols["w"].append(w)
        left -= m
    r, k2, ym2, w = (np.concatenate(cols[k]) for k in ("r", "k2", "ym2", "w"))
    eps = float(small_r) * float(length)
    if eps > 0 and n >= 4 and np.any(r < eps):
        return _stratified_hinged_statistics(r, k2, ym2, n, eps, length, axial_stiffness,
                                             shear_stiffness, bending_stiffness, kT)
    mean_r = weighted_mean(r, w)
    ms = weighted_mean(r ** 2, w)
    var = ms[0] - mean_r[0] ** 2
    _, var_se = weighted_mean((r - mean_r[0]) ** 2, w)
    out = {"mean": mean_r, "variance": (float(var), var_se), "mean_square": ms,
           "mean_square_curvature": weighted_mean(k2, w)}
    if n % 2 == 0:
        out["mean_square_midpoint"] = weighted_mean(ym2, w)
    return out


def _stratified_hinged_statistics(r, k2, ym2, n, eps, length, axial_stiffness,
                                  shear_stiffness, bending_stiffness, kT):
    """The estimates of :func:`hinged_chain_statistics` with the region R < eps taken
    from the exact free end-to-end density (docs/THEORY.md section 10.9)."""
    from polyfem.theory.chain_density import free_chain_end_density

    x, wq = np.polynomial.legendre.leggauss(24)
    rq = eps * (x + 1) / 2
    f, f_err = free_chain_end_density(rq, length, n, axial_stiffness, shear_stiffness,
                                      bending_stiffness, kT)
    jac = 2 * np.pi * wq * eps / 2
    d = np.array([np.sum(jac * f * rq ** j) for j in range(3)])       # exact stratum moments
    d_err = np.array([np.sum(jac * f_err * rq ** j) for j in range(3)])
    m = r.size
    out_ = r >= eps
    inv = np.where(out_, 1.0 / r, 0.0)
    # outer sample terms R^(j-1) 1{R >= eps}, j = 0, 1, 2
    terms = [inv, out_.astype(float), np.where(out_, r, 0.0)]
    nj = d + np.array([t.mean() for t in terms])
    n0, n1, n2 = nj
    mean_r, mean_sq = n1 / n0, n2 / n0
    var = mean_sq - mean_r ** 2

    def se(grad, det_grad):
        infl = sum(g * (t - t.mean()) for g, t in zip(grad, terms))
        stat = infl.std(ddof=1) / np.sqrt(m)
        return float(np.hypot(stat, np.dot(np.abs(det_grad), d_err)))

    g_mean = np.array([-n1 / n0 ** 2, 1 / n0, 0.0])
    g_sq = np.array([-n2 / n0 ** 2, 0.0, 1 / n0])
    g_var = g_sq - 2 * mean_r * g_mean
    out = {"mean": (float(mean_r), se(g_mean, g_mean)),
           "mean_square": (float(mean_sq), se(g_sq, g_sq)),
           "variance": (float(var), se(g_var, g_var))}

    inside = ~out_
    w_in = np.where(inside, 1.0 / np.maximum(r, 1e-300), 0.0)

    def stratified(a):
        # <a>_h = (d0 A_in + mean(a inv)) / (d0 + mean(inv)), A_in the weighted mean inside
        c_bar, e_bar = w_in.mean(), (a * w_in).mean()
        b_bar, a_bar = (a * inv).mean(), inv.mean()
        a_in = e_bar / c_bar
        num, den = d[0] * a_in + b_bar, d[0] + a_bar
        value = num / den
        infl = ((inv * a - b_bar) - value * (inv - a_bar)
                + d[0] * ((a * w_in - e_bar) - a_in * (w_in - c_bar)) / c_bar) / den
        stat = infl.std(ddof=1) / np.sqrt(m)
        return float(value), float(np.hypot(stat, abs(a_in - value) / den * d_err[0]))

    out["mean_square_curvature"] = stratified(k2)
    if n % 2 == 0:
        out["mean_square_midpoint"] = stratified(ym2)
    return out
