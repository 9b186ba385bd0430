"""The docking simulator's numbers (``conf/env/docking.yaml``; parsed and checked in the
experiment layer, ``torch_ctrl/experiments/_docking_config.py``).

Every number lives in config; ``docs/docking.md`` gives each one's source or marks it an
assumption. Units: m, s, kg, N, N m, rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

LOOPS = ("range", "attitude", "lateral")


@dataclass(frozen=True)
class Loop:
    """Design of one PD loop: closed-loop bandwidth (rad/s) and damping ratio."""

    bandwidth: float
    damping: float


@dataclass(frozen=True)
class Mismatch:
    """How the simulated plant departs from the design model (``env.mismatch``; issue 12's
    robustness test of the thesis's claim that learning compensates for incomplete modelling,
    wear and environmental fluctuations, chapter 8). Every controller, the navigation filter and
    the learners' known model keep the nominal ``DockingParams``; only the plant changes.

    ``mass``: relative change of the chaser's mass (0.3: +30 %; all three translation axes).
    ``thrust``: fraction of the commanded lateral (y, z) thrust the thrusters deliver.
    ``disturbance``: factors of the port motion's amplitude and of its period (both axes).
    """

    mass: float = 0.0
    thrust: float = 1.0
    disturbance: tuple[float, float] = (1.0, 1.0)

    def plant(self, p: "DockingParams") -> "DockingParams":
        """The plant's parameters: the design ``p`` with this mass and port motion."""
        amp, per = self.disturbance
        return replace(p, mass=p.mass * (1.0 + self.mass),
                       amplitude=tuple(a * amp for a in p.amplitude),
                       period=tuple(t * per for t in p.period), mismatch=Mismatch())


@dataclass(frozen=True)
class DockingParams:
    """Physical, sensor, timing and trial parameters of the ATV-ISS docking simulator."""

    orbit_rate: float                 # n, rad/s
    mass: float                       # chaser mass, kg
    inertia: tuple[float, float, float]  # chaser (roll, pitch, yaw) inertia, kg m^2
    port_arm: float                   # chaser CoM to chaser docking port, m
    target_arm: float                 # ISS CoM to ISS docking port, m
    hold_distance: float              # port-to-port hold distance, m
    thrust_max: float                 # per translation axis, N
    torque_max: float                 # per attitude axis, N m
    amplitude: tuple[float, float]    # port lateral saw-tooth amplitude (y, z), m
    period: tuple[float, float]       # saw-tooth period (y, z), s
    rise_fraction: tuple[float, float]  # fraction of the period spent rising (y, z)
    harmonics: int                    # Fourier terms of the saw-tooth
    random_phase: bool                # draw each learner's disturbance phases from its seed
    position_noise: float             # sensor 1-sigma, m
    angle_noise: float                # sensor 1-sigma, rad
    filter_alpha: float               # alpha-beta filter position gain
    filter_beta: float                # alpha-beta filter velocity gain
    plant_dt: float                   # plant integration step, s
    sensor_period: float              # sensor (navigation) period, s
    controller_dt: float              # controller step, s
    error_bound: float                # |e_rtrans|, |e_p2p| bound, m
    rate_bound: float                 # |d e_rtrans/dt|, |d e_p2p/dt| bound, m/s
    success_time: float               # a trial succeeds after this long inside the bounds, s
    duration: float                   # length of the run, s
    reward: str                       # linear (7.4), saddle (7.5) or sqrt (7.6)
    loops: dict[str, Loop]            # PD designs of the range, attitude and lateral loops
    mismatch: Mismatch = field(default_factory=Mismatch)  # the plant's departures from this design

    @property
    def plant_every(self) -> int:
        """Controller steps per plant step."""
        return round(self.plant_dt / self.controller_dt)

    @property
    def sensor_every(self) -> int:
        """Plant steps per sensor instant."""
        return round(self.sensor_period / self.plant_dt)

    @property
    def hold_x(self) -> float:
        """V-bar coordinate of the chaser's CoM at the hold point (ISS CoM at the origin)."""
        return -(self.target_arm + self.hold_distance + self.port_arm)
