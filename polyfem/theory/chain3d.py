"""Exact equilibrium of the discrete 3-D chain (the oracle of the 3-D sampler).

Imports nothing of the simulator (numpy and scipy only), so it can check it.

For free and grafted chains of the one-point Simo-Reissner element
(docs/model3d.md, section 4) the element strains are independent in
equilibrium under exp(-U/kBT) with respect to Lebesgue measure on positions
and Haar measure on each node's rotation:

- translational strains Gamma_e = (axial, shear 2, shear 3) are Gaussian with
  covariance kBT/l0 diag(EA, k2GA, k3GA)^-1;
- the relative rotation Lambda_e = R_e^T R_{e+1} = exp(hat(psi_e)), psi_e = l0 K_e,
  has the density  exp(-psi^T D psi/(2 l0 kBT)) 2 (1 - cos|psi|)/|psi|^2
  on the ball |psi| <= pi (all of SO(3)), D = diag(GJ, EI2, EI3).

The end-to-end vector is sum_e l0 R_e exp(psi_e/2) (E1 + Gamma_e), so

    <R^2> = l0^2 [N (1 + tr Cov Gamma) + 2 sum_{d=1}^{N-1} (N - d) a^2 m^(d-1)]

with a = <exp(hat(psi)/2)>_11 and m = <exp(hat(psi))>_11 (both expectations are
diagonal matrices by the sign symmetries of the density). :func:`rotation_moments`
evaluates them by quadrature; :func:`sample_relative_rotations` draws psi exactly
(rejection from the Gaussian, acceptance probability the Haar factor <= 1) and
:func:`sample_chains` builds whole chains, the oracle for observables without a
closed form (grafted tip cloud, tip twist).

Units: um, pN, pN um (kBT), rad.
"""
from __future__ import annotations

import numpy as np

from .chain import weighted_mean

__all__ = ["rotation_moments", "free_chain_mean_square_end_to_end",
           "wlc_mean_square_end_to_end_3d", "sample_relative_rotations", "sample_chains",
           "sample_chain_nodes", "sample_hinged_chains", "hinged_chain_statistics"]


def _quadrature(l0, kT, d, n_r=160, n_t=96, n_p=48):
    """Nodes (psi (M, 3)) and weights of the relative-rotation density, normalised."""
    d = np.asarray(d, dtype=float)
    sigma_max = np.sqrt(l0 * kT / d.min())
    rmax = min(np.pi, 14.0 * sigma_max)
    xr, wr = np.polynomial.legendre.leggauss(n_r)
    r = 0.5 * rmax * (xr + 1.0)
    wr = 0.5 * rmax * wr
    xt, wt = np.polynomial.legendre.leggauss(n_t)  # cos(theta) in [-1, 1]
    p = (np.arange(n_p) + 0.5) * 2 * np.pi / n_p
    wp = np.full(n_p, 2 * np.pi / n_p)
    ct = xt
    st = np.sqrt(1 - ct ** 2)
    n = np.stack([np.repeat(ct, n_p), np.outer(st, np.cos(p)).ravel(),
                  np.outer(st, np.sin(p)).ravel()], axis=1)          # (n_t n_p, 3)
    wn = np.outer(wt, wp).ravel()
    quad = n ** 2 @ d                                                  # n^T D n
    # r^2 dr dOmega * Haar 2(1-cos r)/r^2 = 2 (1 - cos r) dr dOmega
    w = (2 * (1 - np.cos(r)) * wr)[:, None] * wn[None, :] * np.exp(
        -np.outer(r ** 2, quad) / (2 * l0 * kT))
    w /= w.sum()
    return r, n, w


def rotation_moments(l0: float, kT: float, torsional_stiffness: float,
                     bending_stiffnesses) -> dict:
    """Moments of one element's relative rotation under its exact (Haar) density.

    Returns a dict with ``a`` = <exp(psi/2)>_11, ``m`` = <exp(psi)>_11 and
    ``psi2`` = (<psi_1^2>, <psi_2^2>, <psi_3^2>) (rad^2), by quadrature (~1e-12).
    """
    d = np.array([torsional_stiffness, bending_stiffnesses[0], bending_stiffnesses[1]], float)
    r, n, w = _quadrature(l0, kT, d)
    n1sq = n[:, 0] ** 2
    half = np.cos(r / 2)[:, None] + (1 - np.cos(r / 2))[:, None] * n1sq[None, :]
    full = np.cos(r)[:, None] + (1 - np.cos(r))[:, None] * n1sq[None, :]
    psi2 = np.array([np.sum(w * np.outer(r ** 2, n[:, k] ** 2)) for k in range(3)])
    return {"a": float(np.sum(w * half)), "m": float(np.sum(w * full)), "psi2": psi2}


def free_chain_mean_square_end_to_end(elements: int, length: float, kT: float, stiffness) -> float:
    """Exact <R^2> (um^2) of the free discrete chain; ``stiffness`` = (EA, k2GA, k3GA,
    GJ, EI2, EI3) (module docstring)."""
    n = int(elements)
    l0 = length / n
    ea, g2, g3, gj, e2, e3 = (float(s) for s in stiffness)
    mom = rotation_moments(l0, kT, gj, (e2, e3))
    tr_gamma = kT / l0 * (1 / ea + 1 / g2 + 1 / g3)
    d = np.arange(1, n)
    s = np.sum((n - d) * mom["a"] ** 2 * mom["m"] ** (d - 1))
    return float(l0 ** 2 * (n * (1 + tr_gamma) + 2 * s))


def wlc_mean_square_end_to_end_3d(length: float, persistence_length: float) -> float:
    """Continuum worm-like chain in 3-D: 2 lp L - 2 lp^2 (1 - exp(-L/lp)), um^2."""
    lp = persistence_length
    return 2 * lp * length - 2 * lp ** 2 * (-np.expm1(-length / lp))


def sample_relative_rotations(size: int, l0: float, kT: float, torsional_stiffness: float,
                              bending_stiffnesses, rng: np.random.Generator) -> np.ndarray:
    """Exact draws (size, 3) of psi = log(R_e^T R_{e+1}) (rejection sampling)."""
    sd = np.sqrt(l0 * kT / np.array([torsional_stiffness, *bending_stiffnesses], float))
    out = np.empty((0, 3))
    while out.shape[0] < size:
        m = int(1.3 * (size - out.shape[0])) + 16
        psi = rng.normal(size=(m, 3)) * sd
        t = np.linalg.norm(psi, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            haar = np.where(t > 1e-6, 2 * (1 - np.cos(t)) / np.maximum(t, 1e-300) ** 2, 1.0)
        keep = (t <= np.pi) & (rng.random(m) < haar)
        out = np.concatenate([out, psi[keep]])
    return out[:size]


def _exp_matrices(psi):
    t = np.linalg.norm(psi, axis=-1)[..., None, None]
    k = np.zeros(psi.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -psi[..., 2], psi[..., 1], -psi[..., 0]
    k = k - np.swapaxes(k, -1, -2)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(t > 1e-8, np.sin(t) / np.maximum(t, 1e-300), 1.0)
        b = np.where(t > 1e-8, (1 - np.cos(t)) / np.maximum(t, 1e-300) ** 2, 0.5)
    return np.eye(3) + a * k + b * (k @ k)


def sample_chains(size: int, elements: int, length: float, kT: float, stiffness,
                  rng: np.random.Generator, grafted: bool = True):
    """Exact equilibrium chains in their first node's frame (R_0 = I, x_0 = 0).

    Returns ``(tip, tip_rotation)``: tip positions (size, 3) um and tip rotation
    matrices (size, 3, 3). For a grafted chain (first node clamped in the
    reference frame, E1 = x) these are the lab quantities; for a free chain
    |tip| is the end-to-end distance.
    """
    del grafted  # both share the law; a free chain is seen from its first node
    n = int(elements)
    l0 = length / n
    ea, g2, g3, gj, e2, e3 = (float(s) for s in stiffness)
    sdg = np.sqrt(kT / l0 / np.array([ea, g2, g3]))
    rot = np.broadcast_to(np.eye(3), (size, 3, 3)).copy()
    tip = np.zeros((size, 3))
    for _ in range(n):
        psi = sample_relative_rotations(size, l0, kT, gj, (e2, e3), rng)
        gam = rng.normal(size=(size, 3)) * sdg
        gam[:, 0] += 1.0
        rr = rot @ _exp_matrices(0.5 * psi)
        tip += l0 * np.einsum("nij,nj->ni", rr, gam)
        rot = rot @ _exp_matrices(psi)
    return tip, rot


def sample_chain_nodes(size: int, elements: int, length: float, kT: float, stiffness,
                       rng: np.random.Generator):
    """Exact free (or grafted) chains with every node: positions (size, N + 1, 3) um and
    frames (size, N + 1, 3, 3) (column 0 the tangent E1), node 0 at the origin with
    R_0 = I; the same law as :func:`sample_chains`."""
    n = int(elements)
    l0 = length / n
    ea, g2, g3, gj, e2, e3 = (float(s) for s in stiffness)
    sdg = np.sqrt(kT / l0 / np.array([ea, g2, g3]))
    x = np.zeros((size, n + 1, 3))
    rot = np.zeros((size, n + 1, 3, 3))
    rot[:, 0] = np.eye(3)
    for e in range(n):
        psi = sample_relative_rotations(size, l0, kT, gj, (e2, e3), rng)
        gam = rng.normal(size=(size, 3)) * sdg
        gam[:, 0] += 1.0
        rr = rot[:, e] @ _exp_matrices(0.5 * psi)
        x[:, e + 1] = x[:, e] + l0 * np.einsum("nij,nj->ni", rr, gam)
        rot[:, e + 1] = rot[:, e] @ _exp_matrices(psi)
    return x, rot


def _chord_frames(chord, rng):
    """Rotations Q (k, 3, 3) with Q chord = s |chord| e_x, s = +-1 with probability 1/2,
    followed by a uniform rotation about x: a draw of the Haar measure conditioned on
    turning the chord onto the x axis (docs/model3d.md section 4.1)."""
    k = chord.shape[0]
    sign = np.where(rng.integers(0, 2, k) == 0, 1.0, -1.0)
    u1 = sign[:, None] * chord / np.linalg.norm(chord, axis=1, keepdims=True)
    helper = np.zeros((k, 3))
    near_z = np.abs(u1[:, 2]) > 0.9
    helper[~near_z, 2] = 1.0
    helper[near_z, 1] = 1.0
    a = np.cross(u1, helper)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(u1, a)                       # (u1, a, b) right-handed: det = +1
    alpha = rng.uniform(0.0, 2 * np.pi, k)[:, None]
    c, s = np.cos(alpha), np.sin(alpha)
    return np.stack([u1, c * a + s * b, -s * a + c * b], axis=1)


def sample_hinged_chains(size: int, elements: int, length: float, kT: float, stiffness,
                         rng: np.random.Generator):
    """Exact weighted equilibrium draws of the hinged 3-D chain with every rotation free
    (polyfem's ``hinged-twist-free`` ends: node 0 held in x, y, z, node N in y, z),
    docs/model3d.md section 4.1.

    The hinged density is the free one times delta^3(x_0) delta(y_N) delta(z_N). In the
    chain coordinates x_N - x_0 = R_0 v(strains); integrating x_0 and then R_0 over
    SO(3) (Haar; R_0 v is uniform on the sphere of radius R = |v|, whose (y, z)
    components have the density 2/(4 pi R^2) at 0, one pole at each of +-R e_x) leaves

        P_hinged(strains) = P_free(strains) / R^2 / <R^-2>_free,

    the strains independent as in the free chain, and the chain turned so that its chord
    lies on +x or -x (probability 1/2 each) with a uniform rotation about x.

    Returns ``positions`` (size, N + 1, 3) um, ``frames`` (size, N + 1, 3, 3) and the
    weights 1/R^2 (1/um^2, not normalised); expectations are sum(w a)/sum(w). In 3-D
    P_free(R) ~ R^2 as R -> 0, so the second moment of the weight diverges (as the integral
    of R^-2): plain weighted means and their standard errors hold only where the chain does
    not fold back to its start (L <~ 1.5 lp); :func:`hinged_chain_statistics` treats the
    nearly closed chains separately.
    """
    x, rot = sample_chain_nodes(size, elements, length, kT, stiffness, rng)
    chord = x[:, -1] - x[:, 0]
    q = _chord_frames(chord, rng)
    xh = np.einsum("kij,knj->kni", q, x)
    xh[:, -1, 1:] = 0.0                         # exactly on the axis (round-off)
    frames = np.einsum("kij,knjl->knil", q, rot)
    r = np.linalg.norm(chord, axis=1)
    return xh, frames, 1.0 / r ** 2


def hinged_chain_statistics(elements: int, length: float, kT: float, stiffness,
                            samples: int = 400_000, rng=0, batch: int = 100_000,
                            small_r: float = 0.3) -> dict:
    """Exact equilibrium of the hinged 3-D chain (twist free) by weighted direct sampling
    (:func:`sample_hinged_chains`): a dict of (value, standard error) for

    * ``mean``, ``variance``, ``mean_square``: R = |x_N - x_0| (um, um^2, um^2);
    * ``y_mid_mean_square``, ``z_mid_mean_square``: <y^2>, <z^2> of the middle node
      (node N/2, N even; um^2), the deflection from the chord; equal by the uniform
      rotation about the chord, each the mean of the two bending planes' values;
    * ``twist_mean_square``: <phi^2> of the tip twist relative to node 0,
      phi = log(R_0^T R_N) . E1 (rad^2).

    The standard errors are delta-method ones of the self-normalised estimates; also
    ``samples`` and ``free_mean_square`` (the unweighted <R^2> of the same draws).

    Near R = 0 the weight 1/R^2 has an infinite second moment, so where at least
    :data:`STRATUM_MIN_DRAWS` draws have R < ``small_r`` L the nearly closed chains are not
    weighted one by one: there the free density of the end-to-end vector is smooth,
    f(R) = f0 (1 + a R^2 + O(R^4)), the stratum's probability and a come from the draws
    inside it (their count and mean R^2, both with finite variance), and its contribution
    to <R^j/R^2>_free is P(R < eps) int_0^eps R^j (1 + a R^2) dR / int_0^eps R^2 (1 + a R^2) dR
    (docs/THEORY.md section 10.9). Other observables take that stratum weight times their
    weighted mean inside it. ``small_r=0`` gives the plain weighted means.

    >>> s = hinged_chain_statistics(4, 1.0, 4e-3, (1e6, 1e6, 1e6, 3.0, 4.0, 4.0),
    ...                             samples=20000, rng=1)
    >>> abs(s["mean"][0] - 1.0) < 1e-3
    True
    """
    rng = np.random.default_rng(rng)
    n = int(elements)
    cols = {k: [] for k in ("r", "ym", "zm", "tw", "w")}
    left = int(samples)
    while left > 0:
        m = min(batch, left)
        x, frames, w = sample_hinged_chains(m, n, length, kT, stiffness, rng)
        cols["r"].append(np.abs(x[:, -1, 0] - x[:, 0, 0]))
        cols["ym"].append(x[:, n // 2, 1] ** 2)
        cols["zm"].append(x[:, n // 2, 2] ** 2)
        rel = np.einsum("kji,kjl->kil", frames[:, 0], frames[:, -1])
        cols["tw"].append(_rotation_vector_e1(rel) ** 2)
        cols["w"].append(w)
        left -= m
    r, ym, zm, tw, w = (np.concatenate(cols[k]) for k in ("r", "ym", "zm", "tw", "w"))
    eps = float(small_r) * float(length)
    if eps > 0 and np.count_nonzero(r < eps) >= STRATUM_MIN_DRAWS:
        others = {"twist_mean_square": tw}
        if n % 2 == 0:
            others.update(y_mid_mean_square=ym, z_mid_mean_square=zm)
        out = _stratified_statistics(r, others, eps)
        out.update(samples=int(r.size), free_mean_square=float(np.mean(r ** 2)))
        return out
    mean_r = weighted_mean(r, w)
    ms = weighted_mean(r ** 2, w)
    _, var_se = weighted_mean((r - mean_r[0]) ** 2, w)
    out = {"samples": int(r.size), "mean": mean_r,
           "variance": (float(ms[0] - mean_r[0] ** 2), var_se), "mean_square": ms,
           "twist_mean_square": weighted_mean(tw, w), "free_mean_square": float(np.mean(r ** 2))}
    if n % 2 == 0:
        out["y_mid_mean_square"] = weighted_mean(ym, w)
        out["z_mid_mean_square"] = weighted_mean(zm, w)
    return out


#: draws below small_r L needed for the stratified estimate of hinged_chain_statistics
STRATUM_MIN_DRAWS = 200


def _stratified_statistics(r, others, eps):
    """<R>, Var R, <R^2> and the hinged means of ``others`` (name: per-draw values) with
    the stratum R < eps from the locally quadratic free density (hinged_chain_statistics);
    delta-method SEs by a numerical gradient over the sample means used."""
    inside = r < eps
    outside = ~inside
    inv2 = np.where(outside, 1.0 / np.where(outside, r, 1.0) ** 2, 0.0)
    in_w = np.where(inside, 1.0 / np.maximum(r, 1e-300) ** 2, 0.0)
    cols = [inside.astype(float), np.where(inside, r ** 2, 0.0), inv2, inv2 * r, inv2 * r ** 2,
            in_w]
    names = list(others)
    for name in names:
        cols += [inv2 * others[name], in_w * others[name]]
    x = np.vstack(cols)
    mu = x.mean(axis=1)

    def moments(m):
        p, r2 = m[0], m[1] / m[0] / eps ** 2
        b = (0.2 - r2 / 3.0) / (r2 / 5.0 - 1.0 / 7.0)       # a eps^2 from <R^2 | stratum>
        den = 1.0 / 3.0 + b / 5.0
        stratum = [p * (1.0 / (j + 1) + b / (j + 3)) / den / eps ** (2 - j) for j in range(3)]
        n0, n1, n2 = (stratum[j] + m[2 + j] for j in range(3))
        vals = [n1 / n0, n2 / n0 - (n1 / n0) ** 2, n2 / n0]
        for i in range(len(names)):
            vals.append((stratum[0] * m[7 + 2 * i] / m[5] + m[6 + 2 * i]) / n0)
        return np.array(vals)

    value = moments(mu)
    grad = np.empty((value.size, mu.size))
    for j in range(mu.size):
        h = 1e-6 * max(abs(mu[j]), 1e-300)
        up, down = mu.copy(), mu.copy()
        up[j] += h
        down[j] -= h
        grad[:, j] = (moments(up) - moments(down)) / (2 * h)
    infl = grad @ (x - mu[:, None])
    se = infl.std(axis=1, ddof=1) / np.sqrt(r.size)
    out = {key: (float(value[i]), float(se[i]))
           for i, key in enumerate(["mean", "variance", "mean_square"] + names)}
    return out


def _rotation_vector_e1(r):
    """E1 component of log(R) of rotation matrices (k, 3, 3), rad."""
    c = np.clip((np.trace(r, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    t = np.arccos(c)
    s = np.sin(t)
    fac = np.where(s > 1e-8, t / np.where(s > 1e-8, 2.0 * s, 1.0), 0.5)
    return fac * (r[:, 2, 1] - r[:, 1, 2])
