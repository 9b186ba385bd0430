"""Chaser dynamics: Clohessy-Wiltshire translation and small-angle rigid-body attitude.

Frame: target local-vertical-local-horizontal (LVLH), origin at the ISS centre of mass, x along
the orbital velocity (V-bar, the docking axis), z radial towards the Earth, y completing the
right-handed frame (minus the orbit normal). Equations (docs/docking.md, Fehse's form of Clohessy-
Wiltshire):

    x_dd = 2 n z_d + Fx/m,   y_dd = -n^2 y + Fy/m,   z_dd = 3 n^2 z - 2 n x_d + Fz/m.

Attitude: three decoupled small-angle axes, ``I_i a_dd = T_i`` (gravity-gradient and orbital-rate
coupling neglected; thesis 6.3 calls this coupling small). The attitude coordinates are the roll
``phi`` and the two lateral deflections ``beta_y`` (slope dy/dx of the chaser's docking axis, a yaw
rotation about z, inertia I_zz) and ``beta_z`` (slope dz/dx, a pitch rotation about y, I_yy).

State ``X`` (P, 12): ``[x, y, z, phi, beta_y, beta_z]`` then their rates. Input ``F`` (P, 6):
``[Fx, Fy, Fz, T_phi, T_beta_y, T_beta_z]``. The model is linear, ``X_d = X A^T + F B^T``, so the
plant is integrated exactly with the input held over a step (zero-order hold).
"""

from __future__ import annotations

import torch

from torch_ctrl.systems.docking.params import DockingParams

STATE_DIM = 12
INPUT_DIM = 6


def continuous_matrices(p: DockingParams, dtype: torch.dtype = torch.float64
                        ) -> tuple[torch.Tensor, torch.Tensor]:
    """``(A, B)`` of ``X_d = A X + B F`` (12x12, 12x6)."""
    n = p.orbit_rate
    a = torch.zeros(STATE_DIM, STATE_DIM, dtype=torch.float64)
    a[:6, 6:] = torch.eye(6, dtype=torch.float64)
    a[6, 8] = 2 * n            # x_dd = 2 n z_d
    a[7, 1] = -n * n           # y_dd = -n^2 y
    a[8, 2] = 3 * n * n        # z_dd = 3 n^2 z - 2 n x_d
    a[8, 6] = -2 * n
    i_xx, i_yy, i_zz = p.inertia
    gains = torch.tensor([1 / p.mass] * 3 + [1 / i_xx, 1 / i_zz, 1 / i_yy], dtype=torch.float64)
    b = torch.zeros(STATE_DIM, INPUT_DIM, dtype=torch.float64)
    b[6:, :] = torch.diag(gains)
    return a.to(dtype), b.to(dtype)


def rowwise(x: torch.Tensor, m: torch.Tensor) -> torch.Tensor:
    """``x m^T`` for a batch of rows ``x`` (..., k), ``m`` (j, k), computed row by row so that a
    learner's numbers do not depend on the batch size (a BLAS matmul may round differently)."""
    return (x[..., None, :] * m).sum(-1)


def f(x: torch.Tensor, u: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Continuous-time dynamics ``X_d = f(X, F)`` (batched, differentiable in ``x`` and ``u``)."""
    return rowwise(x, a) + rowwise(u, b)


def discretize(a: torch.Tensor, b: torch.Tensor, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Exact zero-order-hold discretisation: ``X_{k+1} = A_d X_k + B_d F_k``.

    ``expm([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, I]]`` (Van Loan), computed in float64.
    """
    ns, ni = b.shape
    m = torch.zeros(ns + ni, ns + ni, dtype=torch.float64)
    m[:ns, :ns] = a.double()
    m[:ns, ns:] = b.double()
    e = torch.linalg.matrix_exp(m * dt)
    return e[:ns, :ns].to(a.dtype), e[:ns, ns:].to(a.dtype)
