"""The end-to-end density of the free planar chain near R = 0, from its characteristic
function (docs/THEORY.md section 10.9).

For the free (or grafted) Reissner chain of docs/THEORY.md section 10 the element strains
are independent Gaussians and the chain is rebuilt from node 0. Turned by a uniform rigid
rotation, the end-to-end vector R = r_N - r_0 is isotropic, and its characteristic
function G(k) = <exp(i k . R)> = <J0(k |R|)> follows from a transfer recursion in the
angular Fourier basis of the node rotation psi: element e adds the vector
l0 rho_e t(psi_e + l0 kappa_e/2 + delta_e), (rho, delta) the polar form of the chord
(1 + eps_e, gamma_e), so by Jacobi-Anger (exp(i z cos phi) = sum_m i^m J_m(z) e^(i m phi))
the Fourier coefficients c_p of the partial characteristic function obey

    c'_p = sum_m c_(p-m) A_m(k) exp(-(p - m/2)^2 s^2/2),
    A_m(k) = i^m < J_m(k l0 rho) e^(i m delta) >_(eps, gamma),   s^2 = l0^2 var kappa,

from c_p = delta_p0, and G(k) = c_0 after N elements. The (eps, gamma) average is a
Gauss-Hermite rule. The 2-D density f(r) of R is the inverse Hankel transform of G; near
the ends of the chain it is smooth, so this module evaluates the Gaussian-smoothed density

    f_a(r) = (1/2 pi) int_0^oo G(k) exp(-k^2 a^2/2) J0(k r) k dk
           = f(r) + (a^2/2) lap f + (a^4/8) lap^2 f + ...

(the damping removes the slowly decaying tail that the density's edge at |R| = L gives G)
and extrapolates it to a -> 0 in powers of a^2 (Richardson, three widths). Only the region
|R| << L, far from that edge, is meant: the hinged chain oracle needs f there, where the
weight 1/R of docs/THEORY.md section 10.6 makes direct sampling noisy.

Units: lengths um, EA and k_sGA pN, EI pN um^2, kT pN um; k in 1/um, f in 1/um^2.
This module depends on nothing in the simulator.
"""
from __future__ import annotations

import numpy as np
from scipy.special import j0, jv

from polyfem.theory.chain import chain_strain_variances

__all__ = ["free_chain_characteristic_function", "free_chain_end_density",
           "free_chain_end_to_end_moments", "angular_bandwidth"]

# exp(-(p s)^2/2) below exp(-46) ~ 1e-20 is dropped: the angular bandwidth of c_p
_BANDWIDTH_EXPONENT = 46.0


def _chord_rule(var_axial, var_shear):
    """Polar form (rho, delta) and weights of a Gauss-Hermite rule for the chord
    (1 + eps, gamma), eps ~ N(0, var_axial), gamma ~ N(0, var_shear)."""
    # two nodes per strain reproduce its mean and variance; the fourth moment they miss
    # enters at var^2 < 1e-12
    order = 2 if max(var_axial, var_shear) < 1e-6 else 12
    x, w = np.polynomial.hermite_e.hermegauss(order)
    w = w / w.sum()
    eps, gam = np.meshgrid(x * np.sqrt(var_axial), x * np.sqrt(var_shear), indexing="ij")
    return np.hypot(1 + eps, gam).ravel(), np.arctan2(gam, 1 + eps).ravel(), np.outer(w, w).ravel()


def angular_bandwidth(length, elements, bending_stiffness, kT):
    """The number P of angular Fourier modes per side that the recursion keeps:
    exp(-(P s)^2/2) = 1e-20, s^2 = l0 kT/EI. The cost grows like N P^2 per wavenumber,
    so stiff, finely meshed chains (L/lp = 0.1 at N = 80: P ~ 270) are expensive."""
    l0 = float(length) / int(elements)
    s2 = l0 * kT / float(bending_stiffness)
    return int(np.ceil(np.sqrt(2 * _BANDWIDTH_EXPONENT / s2)))


def free_chain_characteristic_function(k, length, elements, axial_stiffness, shear_stiffness,
                                       bending_stiffness, kT):
    """G(k) = <J0(k |R|)> of the free planar chain's end-to-end vector (module docstring),
    for wavenumbers ``k`` (1/um). Truncation: angular modes with exp(-(p s)^2/2) < 1e-20
    and Bessel orders beyond k l0 rho + 12 + 4 (k l0 rho)^(1/3) are dropped.

    >>> from polyfem.theory.chain import chain_mean_square_end_to_end
    >>> k = 1e-3                            # 1 - G = k^2 <R^2>/4 + O(k^4) at small k
    >>> g = free_chain_characteristic_function([0.0, k], 1.0, 4, None, None, 0.5, 4e-3)
    >>> float(g[0]), round(float(4 * (1 - g[1]) / k ** 2), 5)
    (1.0, 0.99913)
    >>> round(float(chain_mean_square_end_to_end(1.0, 4, None, None, 0.5, 4e-3)), 5)
    0.99913
    """
    n = int(elements)
    l0 = float(length) / n
    ve, vg, vk = chain_strain_variances(l0, axial_stiffness, shear_stiffness,
                                        bending_stiffness, kT)
    s2 = l0 ** 2 * vk
    if s2 <= 0:
        raise ValueError("the bending stiffness must be finite: the rigid rod has no density")
    k = np.atleast_1d(np.asarray(k, float))
    rho, delta, weight = _chord_rule(ve, vg)
    p_max = angular_bandwidth(length, n, bending_stiffness, kT)
    z_max = float(k.max()) * l0 * float(rho.max())
    m_max = int(min(2 * p_max + 4, np.ceil(z_max + 12 + 4 * z_max ** (1 / 3))))
    ms = np.arange(-m_max, m_max + 1)
    a = np.zeros((k.size, ms.size), complex)
    for r_, d_, w_ in zip(rho, delta, weight):
        a += w_ * jv(ms[None, :], k[:, None] * l0 * r_) * np.exp(1j * ms * d_)[None, :]
    a *= (1j) ** ms[None, :]
    # c' = T(k) c with T_pq = A_(p-q) exp(-((p + q)/2)^2 s^2/2): a band matrix per k
    ps = np.arange(-p_max, p_max + 1)
    diff = ps[:, None] - ps[None, :]
    inband = np.abs(diff) <= m_max
    damp = np.where(inband, np.exp(-((ps[:, None] + ps[None, :]) / 2) ** 2 * s2 / 2), 0.0)
    index = np.clip(diff + m_max, 0, 2 * m_max)
    out = np.empty(k.size)
    block = max(1, int(2 ** 22 // ps.size ** 2))
    for lo in range(0, k.size, block):
        t = a[lo:lo + block][:, index] * damp[None]
        c = np.zeros((t.shape[0], ps.size), complex)
        c[:, p_max] = 1.0
        for _ in range(n):
            c = np.einsum("kpq,kq->kp", t, c)
        out[lo:lo + block] = c[:, p_max].real
    return out


def free_chain_end_density(r, length, elements, axial_stiffness, shear_stiffness,
                           bending_stiffness, kT, widths=(0.02, 0.03, 0.04)):
    """The 2-D density f(|R| = r) (1/um^2) of the free chain's end-to-end vector at radii
    ``r`` well inside the chain's reach, and an estimate of its extrapolation error.

    f is the a -> 0 limit of the Gaussian-smoothed density f_a (module docstring) from the
    ``widths`` a (in units of the length L), fitted by f + c1 a^2 + c2 a^4; the error
    estimate is the difference from the two-width fit f + c1 a^2 on the narrower two.
    Returns (f, error), arrays like ``r``. Meant for r below ~0.5 L.
    """
    r = np.atleast_1d(np.asarray(r, float))
    widths = np.asarray(widths, float) * float(length)
    k_max = 9.0 / widths.min()            # exp(-k^2 a^2/2) < 1e-17 beyond
    x, w = np.polynomial.legendre.leggauss(48)
    edges = np.linspace(0.0, k_max, 25)
    half = (edges[1:] - edges[:-1])[:, None] / 2
    kk = ((edges[:-1] + edges[1:])[:, None] / 2 + half * x).ravel()
    wk = (half * w).ravel()
    g = free_chain_characteristic_function(kk, length, elements, axial_stiffness,
                                           shear_stiffness, bending_stiffness, kT)
    bessel = j0(np.outer(r, kk)) * (g * kk * wk)[None, :]
    fa = np.array([bessel @ np.exp(-kk ** 2 * a ** 2 / 2) for a in widths]) / (2 * np.pi)
    a2 = widths ** 2
    three = np.linalg.solve(np.vstack([np.ones(3), a2, a2 ** 2]).T, fa)[0]
    two = np.linalg.solve(np.vstack([np.ones(2), a2[:2]]).T, fa[:2])[0]
    return three, np.abs(three - two)


def free_chain_end_to_end_moments(length, elements, axial_stiffness, shear_stiffness,
                                  bending_stiffness, kT, reach=24.0):
    """Exact <R>, Var R and <R^2> of the free (or grafted) planar chain, R = |r_N - r_0|
    (um, um^2, um^2), from its characteristic function (docs/THEORY.md section 10.9):

        <R> = int_0^oo (1 - G(k))/k^2 dk     (2-D: int_0^oo (1 - J0(k r))/k^2 dk = r),

    on [0, K], K = ``reach``/l0, plus 1/K, leaving out int_K^oo G/k^2 dk; ``mean_error``
    is the change of the result when K is halved (the same samples of G), an upper
    estimate of that remainder, and at least 1e-10 <R> (the Gauss-Legendre panels); <R^2>
    is the closed form
    (:func:`polyfem.theory.chain_mean_square_end_to_end`), Var R = <R^2> - <R>^2 with the
    error 2 <R> ``mean_error``. Cost: see :func:`angular_bandwidth`.
    """
    from polyfem.theory.chain import chain_mean_square_end_to_end

    n = int(elements)
    length = float(length)
    l0 = length / n
    k_max = float(reach) / l0
    panels = 2 * int(np.ceil(k_max * length / (16 * np.pi)))  # ~4 periods 2 pi/L per panel
    x, w = np.polynomial.legendre.leggauss(64)
    edges = np.linspace(0.0, k_max, panels + 1)
    half = (edges[1:] - edges[:-1])[:, None] / 2
    kk = ((edges[:-1] + edges[1:])[:, None] / 2 + half * x).ravel()
    wk = (half * w).ravel()
    g = free_chain_characteristic_function(kk, length, n, axial_stiffness, shear_stiffness,
                                           bending_stiffness, kT)
    integrand = wk * (1 - g) / kk ** 2
    mean = float(integrand.sum() + 1 / k_max)
    half_reach = float(integrand[: integrand.size // 2].sum() + 2 / k_max)
    mean_error = max(abs(mean - half_reach), 1e-10 * mean)   # floor: the panel rule's error
    r2 = float(chain_mean_square_end_to_end(length, n, axial_stiffness, shear_stiffness,
                                            bending_stiffness, kT))
    return {"mean": mean, "mean_error": mean_error, "mean_square": r2,
            "variance": r2 - mean ** 2, "variance_error": 2 * mean * mean_error}
