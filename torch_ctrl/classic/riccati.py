"""Algebraic Riccati equations (discrete; continuous for a shaped start) and the sampled-data
designs built on them (LQR, Kalman).

Solver choice: the structure-preserving doubling algorithm (SDA; Chu, Fan and Lin 2005, "A
structure-preserving doubling algorithm for periodic discrete-time algebraic Riccati equations").
For ``X = A^T X A - A^T X B (R + B^T X B)^{-1} B^T X A + Q`` with ``G = B R^{-1} B^T`` it iterates

    W = I + G_k H_k,   A_{k+1} = A_k W^{-1} A_k,   G_{k+1} = G_k + A_k W^{-1} G_k A_k^T,
    H_{k+1} = H_k + A_k^T H_k W^{-1} A_k,      (A_0, G_0, H_0) = (A, G, Q),

and ``H_k`` converges quadratically to the stabilising solution when ``(A, B)`` is stabilisable
and ``(A, Q^{1/2})`` detectable. It is a dozen lines of batched ``torch.linalg`` (float64), needs no
eigenvalue ordering (a Schur-based solver would, and torch has no ordered Schur form), and keeps
scipy out of the dependencies for 2x2 problems; the tests check it against closed-form solutions
and its own residual. The designs here are all discrete-time: the controller is sampled, so the
continuous cost and noise are discretised exactly over a zero-order-hold step (Van Loan 1978,
"Computing integrals involving the matrix exponential").
"""

from __future__ import annotations

import torch


def solve_dare(a: torch.Tensor, b: torch.Tensor, q: torch.Tensor, r: torch.Tensor,
               s: torch.Tensor | None = None, tol: float = 1e-13, max_iter: int = 100
               ) -> torch.Tensor:
    """Stabilising solution ``X`` (..., n, n) of the discrete algebraic Riccati equation

        X = A^T X A - (A^T X B + S) (R + B^T X B)^{-1} (B^T X A + S^T) + Q

    for ``a`` (..., n, n), ``b`` (..., n, m), ``q`` (..., n, n), ``r`` (..., m, m) and the optional
    cross weight ``s`` (..., n, m) (the cost ``x^T Q x + 2 x^T S u + u^T R u``). The cross term is
    removed first (``A - B R^{-1} S^T``, ``Q - S R^{-1} S^T``), then SDA runs in float64.
    Raises ``ValueError`` if an iterate is not finite or it has not converged after ``max_iter``
    doublings.
    """
    a, b, q, r = (t.double() for t in (a, b, q, r))
    if s is not None:
        r_inv_st = torch.linalg.solve(r, s.double().transpose(-1, -2))
        a = a - b @ r_inv_st
        q = q - s.double() @ r_inv_st
    g = b @ torch.linalg.solve(r, b.transpose(-1, -2))
    h = q
    eye = torch.eye(a.shape[-1], dtype=torch.float64).expand_as(a)
    for _ in range(max_iter):
        w = eye + g @ h
        w_inv_a = torch.linalg.solve(w, a)
        w_inv_g = torch.linalg.solve(w, g)
        h_next = h + a.transpose(-1, -2) @ h @ w_inv_a
        g = g + a @ w_inv_g @ a.transpose(-1, -2)
        a = a @ w_inv_a
        if not bool(torch.isfinite(h_next).all()):
            break
        done = (h_next - h).abs().amax() <= tol * h_next.abs().amax().clamp_min(1e-300)
        h = h_next
        if bool(done):
            return 0.5 * (h + h.transpose(-1, -2))
    raise ValueError(f"solve_dare: no convergence (non-finite or {max_iter} doublings): is "
                     "(A, B) stabilisable and (A, Q) detectable?")


def solve_care(a: torch.Tensor, b: torch.Tensor, q: torch.Tensor, r: torch.Tensor,
               tol: float = 1e-12, max_iter: int = 100) -> torch.Tensor:
    """Stabilising solution ``X`` (n, n) of the continuous algebraic Riccati equation
    ``0 = Q + A^T X + X A - X B R^{-1} B^T X``, by the matrix sign function of the Hamiltonian
    ``H = [[A, -B R^-1 B^T], [-Q, -A^T]]`` (Roberts 1971; Byers 1987's determinant scaling):
    ``W = sign(H)`` from ``Z <- (c Z + Z^-1 / c) / 2``, ``c = |det Z|^(-1/2n)``, and ``X`` the
    least-squares solution of ``[W12; W22 + I] X = -[W11 + I; W21]`` (the stable subspace of
    ``H`` is the null space of ``W + I``). Unlike an eigenvector basis it is exact where ``H``
    is defective (the repeated, uncontrolled modes of a discounted problem). Raises
    ``ValueError`` without a stabilising solution (``(A, B)`` not stabilisable or ``(A, Q)``
    not detectable: ``H`` then has eigenvalues on the imaginary axis, or its stable subspace
    has no graph ``[I; X]``, which the least-squares residual shows)."""
    a, b, q, r = a.double(), b.double(), q.double(), r.double()
    n = a.shape[0]
    z = torch.cat([torch.cat([a, -b @ torch.linalg.solve(r, b.T)], 1),
                   torch.cat([-q, -a.T], 1)], 0)
    eye = torch.eye(n, dtype=z.dtype, device=z.device)
    change = torch.inf
    for _ in range(max_iter):
        det = torch.linalg.det(z).abs()
        if not (torch.isfinite(det) and det > 0):
            raise ValueError("solve_care: the Hamiltonian is singular: is (A, B) stabilisable "
                             "and (A, Q) detectable?")
        c = float(det) ** (-1.0 / (2 * n))
        z_next = 0.5 * (c * z + torch.linalg.inv(z) / c)
        last, change = change, float(torch.linalg.matrix_norm(z_next - z, 1)
                                     / torch.linalg.matrix_norm(z, 1))
        z = z_next
        if change <= tol or (change < 1e-8 and change >= last):   # converged, or at rounding
            break
    lhs = torch.cat([z[:n, n:], z[n:, n:] + eye], 0)
    rhs = -torch.cat([z[:n, :n] + eye, z[n:, :n]], 0)
    x = torch.linalg.lstsq(lhs, rhs).solution
    if not (bool(torch.isfinite(x).all()) and float(torch.linalg.matrix_norm(lhs @ x - rhs))
            < 1e-6 * (1 + float(x.abs().max()))):
        raise ValueError("solve_care: no stabilising solution: is (A, B) stabilisable and "
                         "(A, Q) detectable?")
    return 0.5 * (x + x.T)


def dlqr(a: torch.Tensor, b: torch.Tensor, q: torch.Tensor, r: torch.Tensor,
         s: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Discrete LQR: gain ``K`` (..., m, n) of ``u = -K x`` minimising
    ``sum x^T Q x + 2 x^T S u + u^T R u`` for ``x+ = A x + B u``, and the Riccati solution ``X``."""
    x = solve_dare(a, b, q, r, s)
    a, b, r = a.double(), b.double(), r.double()
    rhs = b.transpose(-1, -2) @ x @ a
    if s is not None:
        rhs = rhs + s.double().transpose(-1, -2)
    return torch.linalg.solve(r + b.transpose(-1, -2) @ x @ b, rhs), x


def kalman_gain(a: torch.Tensor, c: torch.Tensor, qn: torch.Tensor, rn: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """Steady-state Kalman filter of ``x+ = A x + w``, ``y = C x + v`` (``cov w = Qn``,
    ``cov v = Rn``): the measurement-update gain ``L`` (..., n, p) of ``x <- x + L (y - C x)`` and
    the a-priori covariance ``P``, the solution of the filter Riccati equation (the dual of LQR)

        P = A P A^T - A P C^T (C P C^T + Rn)^{-1} C P A^T + Qn,   L = P C^T (C P C^T + Rn)^{-1}.
    """
    at, ct = a.double().transpose(-1, -2), c.double().transpose(-1, -2)
    p = solve_dare(at, ct, qn, rn)
    pct = p @ ct
    gain = torch.linalg.solve(c.double() @ pct + rn.double(), pct.transpose(-1, -2))
    return gain.transpose(-1, -2), p


def zoh_cost(a: torch.Tensor, b: torch.Tensor, q: torch.Tensor, r: torch.Tensor, dt: float
             ) -> tuple[torch.Tensor, ...]:
    """Exact sampled-data form of the continuous cost ``integral x^T Q x + u^T R u dt`` with ``u``
    held over steps of ``dt`` for ``x_d = A x + B u``: ``(A_d, B_d, Q_d, R_d, S_d)``.

    With ``F = [[A, B], [0, 0]]`` and ``W = diag(Q, R)``: ``expm([[-F^T, W], [0, F]] dt) =
    [[., E], [0, Phi]]``, ``Phi = [[A_d, B_d], [0, I]]``,
    ``Phi^T E = [[Q_d, S_d], [S_d^T, R_d]]``
    (Van Loan 1978, theorem 1).
    """
    n, m = b.shape[-2], b.shape[-1]
    k = n + m
    f = torch.zeros(*a.shape[:-2], k, k, dtype=torch.float64)
    f[..., :n, :n] = a.double()
    f[..., :n, n:] = b.double()
    w = torch.zeros_like(f)
    w[..., :n, :n] = q.double()
    w[..., n:, n:] = r.double()
    big = torch.zeros(*a.shape[:-2], 2 * k, 2 * k, dtype=torch.float64)
    big[..., :k, :k] = -f.transpose(-1, -2)
    big[..., :k, k:] = w
    big[..., k:, k:] = f
    e = torch.linalg.matrix_exp(big * dt)
    phi = e[..., k:, k:]
    cost = phi.transpose(-1, -2) @ e[..., :k, k:]
    cost = 0.5 * (cost + cost.transpose(-1, -2))
    return (phi[..., :n, :n], phi[..., :n, n:], cost[..., :n, :n], cost[..., n:, n:],
            cost[..., :n, n:])


def zoh_noise(a: torch.Tensor, qc: torch.Tensor, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
    """``(A_d, Q_d)`` of ``x_d = A x + w`` with white ``w`` of spectral density ``Qc`` sampled
    every ``dt``: ``Q_d = integral_0^dt e^{A s} Qc e^{A^T s} ds``, from
    ``expm([[-A, Qc], [0, A^T]] dt) = [[., M], [0, A_d^T]]``, ``Q_d = A_d M`` (Van Loan 1978)."""
    n = a.shape[-1]
    big = torch.zeros(*a.shape[:-2], 2 * n, 2 * n, dtype=torch.float64)
    big[..., :n, :n] = -a.double()
    big[..., :n, n:] = qc.double()
    big[..., n:, n:] = a.double().transpose(-1, -2)
    e = torch.linalg.matrix_exp(big * dt)
    ad = e[..., n:, n:].transpose(-1, -2)
    qd = ad @ e[..., :n, n:]
    return ad, 0.5 * (qd + qd.transpose(-1, -2))
