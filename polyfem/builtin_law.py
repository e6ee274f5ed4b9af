"""The built-in linear section response, as plain Python of the response signature.

``response(strain[3], params[:], stress[3], tangent[3, 3]) -> W`` (the contract
in :mod:`polyfem.material`): strains (eps, gamma, kappa), the parameter row
``[EA, k_s G A, EI]`` (pN, pN, pN um^2), the stress resultants (N, V, M) and the
section tangent written in place, the energy per unit length returned:

    W = (EA eps^2 + k_s G A gamma^2 + EI kappa^2) / 2.

It lives below both of its users and imports nothing: :mod:`polyfem.material`
compiles it into the first-class ``linear_response`` that laws carry, and
:mod:`polyfem.kernels.element` compiles the same function for inlining into the
element, so the material reaches the kernels as data and the kernels import no
layer above them.
"""


def linear_response(strain, params, stress, tangent):
    """The linear law N = EA eps, V = k_s G A gamma, M = EI kappa; returns W (pN)."""
    ea = params[0]
    ga = params[1]
    ei = params[2]
    stress[0] = ea * strain[0]
    stress[1] = ga * strain[1]
    stress[2] = ei * strain[2]
    for i in range(3):
        for j in range(3):
            tangent[i, j] = 0.0
    tangent[0, 0] = ea
    tangent[1, 1] = ga
    tangent[2, 2] = ei
    return 0.5 * (ea * strain[0] ** 2 + ga * strain[1] ** 2 + ei * strain[2] ** 2)
