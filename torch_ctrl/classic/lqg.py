"""LQG lateral controller of the docking: sampled-data LQR plus a steady-state Kalman filter.

The optimal linear controller for reward 7.5 under Gaussian noise (issue 12, item 1): the bar a
learned lateral controller must be measured against.

**Model** (per lateral axis, state ``x = (e, e_d)``, input the lateral force ``F``). With the
chaser aligned to the docking axis, the port-to-port error is the guidance point minus the CoM,
``e = g - c`` (docs/docking.md, R-transform); Clohessy-Wiltshire (``dynamics``) gives
``c_dd = k c + F/m`` with ``k = -n^2`` (y) and ``k = 3 n^2`` (z), so

    e_dd = k e - F/m + (g_dd - k g),

the last term (the ISS port's motion, ``g = 2.5 w`` at the hold point) is the disturbance.

**Cost** (eq. 7.5): ``integral x^T Q x + R F^2 dt`` with ``Q`` the quadratic form of the saddle
reward, ``-r = 42 (e^2 + 10 e e_d + 100 e_d^2) = x^T Q x`` (taken from ``rewards.saddle`` by its
Hessian; ``state_weight`` may replace it, ``error_weight`` keeps ``42 e^2`` alone, the weight of
the RMS-against-fuel frontier), and ``R`` (``control_weight``, per N^2) the one free weight. In
continuous time the cross term ``420 e e_d = d(210 e^2)/dt`` only adds a boundary term; for a
plant without stiffness,
``K = (sqrt(q_11/R), sqrt((2 m sqrt(q_11 R) + q_22)/R))`` (tested). A PD-like reference:
``R = q_11 / (m w^2)^2`` gives ``K_p = m w^2``.

**Sampled data.** The controller acts every ``controller_dt`` with its command held (zero-order
hold): ``A_d, B_d`` and the cost ``Q_d, R_d, S_d`` are the exact discretisation of the continuous
ones over that step (``riccati.zoh_cost``), so the gain is the exact sampled-data LQR.

**Disturbance model for the filter** (a choice): the guidance point moves as an integrated random
walk, ``g_dd`` white with density ``q`` (m^2/s^3), so ``e`` is a double integrator driven by white
acceleration noise and the filter needs no extra state. The saw-tooth (``disturbance``) has a
piecewise-constant port velocity that jumps by ``2 A / (T r (1 - r))`` twice per period ``T``
(rise fraction ``r``, amplitude ``A``); a random walk with the same variance growth has
``q = 2 dv^2 / T`` with ``dv`` the guidance point's jump (2.5 times the port's). That is
``port_velocity_density``; ``process_noise_scale`` (default 1) multiplies it (the tuning constant).
Ramps of the port are then tracked without steady error (they are no disturbance of ``e_dd``).

**Sensor.** The rendezvous sensor measures the port-to-port offset with white noise
``position_noise`` every ``sensor_period`` (``navigation``); the R-transformed error adds the
attitude channel, ``e_rtrans = -delta_p + d_c rho``, noise ``sqrt(sigma_p^2 + (d_c sigma_a)^2)``
(``measurement_noise``). The filter takes the *raw* measured error (not the alpha-beta navigation
output, whose noise is coloured). Its gain is the steady-state Kalman gain of the sensor-period
system (``A_d`` over ``sensor_period``, the random walk's noise over it by ``riccati.zoh_noise``);
between sensor instants the estimate is predicted with the model and the applied (saturated)
forces at every controller step. The LQR gain acts on the filtered estimate (certainty
equivalence).

**Rates and the plant's averaging.** ``act`` predicts over one ``controller_dt`` with its own
command; the simulator applies the mean of the commands of a plant step over the whole plant step.
The two agree exactly when ``controller_dt == plant_dt`` (the default 1 s) and, at the thesis's
0.02 s / 1 s, give the same velocity and a position that differs only by the timing of the
impulse within the second.

**Riccati equations**: ``riccati`` (a doubling solver in float64 torch rather than scipy, which
is no dependency; its docstring says why). Both designs are discrete-time and per axis.

Interface (``LQG``): batched over P learners and the two lateral axes (y, z): ``reset(mask)``,
``observe(measured (P, 2))`` at sensor instants, ``act() -> force (P, 2)`` at controller steps,
``state_dict``/``load_state_dict``. Designed by ``design_lqg(params, control_weight, ...)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torch_ctrl.classic import riccati
from torch_ctrl.errors import CheckpointError
from torch_ctrl.systems.docking import dynamics
from torch_ctrl.systems.docking.params import DockingParams
from torch_ctrl.systems.docking.rewards import saddle

MEASUREMENTS = ("p2p", "rtrans")


def reward_weight() -> torch.Tensor:
    """``Q`` (2x2) with ``-saddle(e, e_d) = x^T Q x`` (eq. 7.5): ``42 [[1, 5], [5, 100]]``."""
    hess = torch.autograd.functional.hessian(
        lambda x: -saddle(x[0], x[1]), torch.zeros(2, dtype=torch.float64))
    return 0.5 * hess


def error_weight() -> torch.Tensor:
    """``Q = diag(q_11, 0)`` of ``reward_weight``: the error alone, the weight of the RMS e_p2p
    against fuel frontier (``state_weight: error``)."""
    return torch.diag(torch.stack([reward_weight()[0, 0], torch.zeros((), dtype=torch.float64)]))


STATE_WEIGHTS = {"reward": reward_weight, "error": error_weight}


def lateral_error_model(p: DockingParams) -> tuple[torch.Tensor, torch.Tensor]:
    """Continuous ``(A, B)`` of ``x_d = A x + B F`` per axis: ``A`` (2, 2, 2), ``B`` (2, 2, 1).

    ``x = (e, e_d)``, ``e_dd = k e - F/m`` with the Clohessy-Wiltshire stiffness ``k`` of y and z
    and ``1/m`` read from ``dynamics.continuous_matrices``.
    """
    a_full, b_full = dynamics.continuous_matrices(p)
    a = torch.zeros(2, 2, 2, dtype=torch.float64)
    b = torch.zeros(2, 2, 1, dtype=torch.float64)
    for i, j in enumerate((1, 2)):          # y, z position indices of the plant state
        a[i, 0, 1] = 1.0
        a[i, 1, 0] = a_full[6 + j, j]
        b[i, 1, 0] = -b_full[6 + j, j]
    return a, b


def port_velocity_density(p: DockingParams) -> torch.Tensor:
    """Density ``q`` (2,) (m^2/s^3, y and z) of the random walk of the guidance point's velocity
    with the saw-tooth's variance growth: ``q = 2 dv^2 / T``, ``dv = G 2 A / (T r (1 - r))``,
    ``G = (L_t + D + d_c) / L_t`` (the guidance point moves G times as far as the port)."""
    ratio = -p.hold_x / p.target_arm
    q = [2 * (ratio * 2 * amp / (per * r * (1 - r))) ** 2 / per
         for amp, per, r in zip(p.amplitude, p.period, p.rise_fraction)]
    return torch.tensor(q, dtype=torch.float64)


def measurement_noise(p: DockingParams, measurement: str = "rtrans") -> float:
    """1-sigma noise (m) of one raw measured lateral error: ``p2p`` (``-delta_p``) or ``rtrans``
    (``-delta_p + d_c rho``)."""
    if measurement not in MEASUREMENTS:
        raise ValueError(f"measurement={measurement!r}: expected one of {MEASUREMENTS}")
    if measurement == "p2p":
        return p.position_noise
    return (p.position_noise ** 2 + (p.port_arm * p.angle_noise) ** 2) ** 0.5


@dataclass(frozen=True)
class LQGDesign:
    """Per-axis (y, z) design, float64: ``u = sat(K x_hat)``, ``x_hat <- x_hat + L (y - e_hat)``."""

    gain: torch.Tensor          # K (2, 2): force per (e, e_d), positive like PD's (K_p, K_d)
    kalman_gain: torch.Tensor   # L (2, 2): estimate correction per unit innovation
    a_d: torch.Tensor           # (2, 2, 2) transition over controller_dt
    b_d: torch.Tensor           # (2, 2) input column over controller_dt
    thrust_max: float           # N
    riccati: torch.Tensor       # X (2, 2, 2) of the sampled-data LQR
    covariance: torch.Tensor    # P (2, 2, 2) a-priori covariance at the sensor instants


def design_lqg(p: DockingParams, control_weight: float, process_noise_scale: float = 1.0,
               measurement: str = "rtrans", state_weight: torch.Tensor | None = None) -> LQGDesign:
    """LQG design of both lateral axes from the simulator's parameters.

    ``control_weight``: ``R`` (per N^2, > 0); ``process_noise_scale``: multiplies
    ``port_velocity_density`` (> 0); ``measurement``: which raw error ``observe`` receives
    (``MEASUREMENTS``); ``state_weight``: ``Q`` (2x2), default ``reward_weight()``.
    """
    if not control_weight > 0:
        raise ValueError(f"control_weight={control_weight}: must be > 0")
    if not process_noise_scale > 0:
        raise ValueError(f"process_noise_scale={process_noise_scale}: must be > 0")
    a, b = lateral_error_model(p)
    q = (reward_weight() if state_weight is None else state_weight.double()).expand(2, 2, 2)
    r = torch.full((2, 1, 1), float(control_weight), dtype=torch.float64)
    a_d, b_d, q_d, r_d, s_d = riccati.zoh_cost(a, b, q, r, p.controller_dt)
    k, x = riccati.dlqr(a_d, b_d, q_d, r_d, s_d)
    qc = torch.zeros(2, 2, 2, dtype=torch.float64)
    qc[:, 1, 1] = process_noise_scale * port_velocity_density(p)
    a_s, q_s = riccati.zoh_noise(a, qc, p.sensor_period)
    c = torch.tensor([[1.0, 0.0]], dtype=torch.float64).expand(2, 1, 2)
    rn = torch.full((2, 1, 1), measurement_noise(p, measurement) ** 2, dtype=torch.float64)
    l_gain, cov = riccati.kalman_gain(a_s, c, q_s, rn)
    return LQGDesign(gain=-k[:, 0, :], kalman_gain=l_gain[..., 0], a_d=a_d, b_d=b_d[..., 0],
                     thrust_max=p.thrust_max, riccati=x, covariance=cov)


class LQG:
    """Batched LQG lateral controllers: P learners x 2 axes, estimate ``(e_hat, e_hat_d)``.

    Call order per controller step: ``force = act()`` (command from the current estimate, then
    the estimate is predicted one ``controller_dt`` ahead with it), the plant step, and at a sensor
    instant ``observe(measured)`` (the raw measured error, after the plant step); after a bound
    crossing, ``reset(failed)`` (the simulator restarts in perfect alignment: errors and rates 0).
    Products are computed element by element so a learner's numbers do not depend on P.
    """

    def __init__(self, design: LQGDesign, population: int, dtype: torch.dtype = torch.float64,
                 device: str | torch.device = "cpu") -> None:
        t = lambda v: v.to(dtype=dtype, device=device)  # noqa: E731
        self.gain, self.kalman_gain = t(design.gain), t(design.kalman_gain)
        self.a_d, self.b_d = t(design.a_d), t(design.b_d)
        self.thrust_max = design.thrust_max
        self.estimate = torch.zeros(population, 2, 2, dtype=dtype, device=device)

    def reset(self, mask: torch.Tensor) -> None:
        """Restart the learners in ``mask`` (P,) in perfect alignment: estimate zero."""
        self.estimate = torch.where(mask[:, None, None], torch.zeros_like(self.estimate),
                                    self.estimate)

    def observe(self, measured: torch.Tensor) -> None:
        """Kalman measurement update with the raw measured lateral errors (P, 2) (m)."""
        innovation = measured.to(self.estimate) - self.estimate[..., 0]
        self.estimate = self.estimate + self.kalman_gain * innovation[..., None]

    def act(self) -> torch.Tensor:
        """Saturated lateral forces (P, 2) (N) from the estimate; then predicts it with them."""
        force = (self.gain * self.estimate).sum(-1).clamp(-self.thrust_max, self.thrust_max)
        self.estimate = ((self.a_d * self.estimate[..., None, :]).sum(-1)
                         + self.b_d * force[..., None])
        return force

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The estimate and the gains it was made with."""
        return {"estimate": self.estimate.clone(), "gain": self.gain.clone(),
                "kalman_gain": self.kalman_gain.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore the estimate; ``CheckpointError`` if the gains or the population differ."""
        for key in ("gain", "kalman_gain"):
            if not torch.equal(state[key].to(getattr(self, key)), getattr(self, key)):
                raise CheckpointError(f"LQG checkpoint: '{key}' differs from this design")
        if state["estimate"].shape != self.estimate.shape:
            raise CheckpointError(f"LQG checkpoint: estimate of shape "
                                  f"{tuple(state['estimate'].shape)}, expected "
                                  f"{tuple(self.estimate.shape)}")
        self.estimate = state["estimate"].to(self.estimate).clone()
