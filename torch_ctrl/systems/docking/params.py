"""The docking simulator's numbers (``conf/env/docking.yaml``; parsed and checked in the
experiment layer, ``torch_ctrl/experiments/_docking_config.py``).

Every number lives in config; ``docs/docking.md`` gives each one's source or marks it an
assumption. Units: m, s, kg, N, N m, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

LOOPS = ("range", "attitude", "lateral")


@dataclass(frozen=True)
class Loop:
    """Design of one PD loop: closed-loop bandwidth (rad/s) and damping ratio."""

    bandwidth: float
    damping: float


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
