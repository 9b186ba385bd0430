"""torch_ctrl: reinforcement learning in continuous time and space (PyTorch).

A reference implementation of the system of the thesis "Reinforcement learning applied to the
docking of the Automated Transfer Vehicle": continuous-time TD learning with exponential
eligibility traces, value-gradient policies, NRBF and MLP approximators, the pendulum swing-up,
the ATV-ISS docking simulator, tabular RL and self-organising maps.
"""

__version__ = "0.1.0"
