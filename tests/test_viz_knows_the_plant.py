"""Figures that know the plant: a return is drawn as a return, a Gymnasium plant's state has its
names, a cart-pole's test trial shows its track limits, the action figure its unit and learner."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import torch

from torch_ctrl.systems.cartpole import CartPole
from torch_ctrl.systems.gym import GymPlant
from torch_ctrl.viz import plant as viz


def test_a_return_is_drawn_as_a_return_with_the_datas_range():
    returns = torch.tensor([[-1300.0, -700.0, -150.0], [-1250.0, -400.0, -80.0]])
    fig = viz.time_in_goal(returns, -200.0, "return")
    ax = fig.axes[0]
    low, high = ax.get_ylim()
    assert ax.get_title().startswith("return per trial")
    assert ax.get_ylabel() == "return (higher is better)"
    assert -1400 < low < -1300 and -80 < high < 0          # the data's range, not from 0
    assert "success (>= -200)" in [t.get_text() for t in ax.get_legend().get_texts()]
    plt.close(fig)


def test_the_time_in_the_goal_keeps_its_seconds_from_zero():
    fig = viz.time_in_goal(torch.tensor([[2.0, 8.0, 12.0]]), 10.0, "t_up")
    ax = fig.axes[0]
    assert ax.get_ylim()[0] == 0 and ax.get_ylabel() == "t_up [s] (higher is better)"
    assert ax.get_title() == "time in the goal region per trial"
    plt.close(fig)


def test_a_gymnasium_plant_names_its_state_action_and_replay():
    plant = GymPlant("Pendulum-v1")
    assert viz.labels(plant) == ["theta [rad]", "omega [rad/s]"]
    assert viz.action_label(plant) == "u (torque = 2 u N m)"
    assert plant.replay == {"kind": "pendulum", "angle": 0}
    other = GymPlant("Pendulum-v1", state=[{"obs": 2}, {"obs": 0}],
                     state_low=[-8.0, -1.0], state_high=[8.0, 1.0])
    assert viz.labels(other) == ["omega [rad/s]", "cos theta"] and other.replay is None


def test_the_cartpole_test_trial_draws_its_track_limits_and_names_its_learner():
    plant = CartPole()
    states = torch.zeros(50, 4, dtype=torch.float64)
    states[:, 0] = torch.linspace(0, 3.0, 50)              # runs off the track
    states[:, 2] = math.pi
    fig = viz.test_trial(states, 0.02, plant, learner=3)
    x_axis = fig.axes[0]
    edges = sorted(line.get_ydata()[0] for line in x_axis.get_lines()[1:])
    assert edges == [-plant.track, plant.track]
    assert "learner 3" in x_axis.get_title()
    plt.close(fig)


def test_the_action_figure_says_its_unit_and_learner():
    fig = viz.actions(torch.zeros(10, 1), 0.05, 1.0, "u (torque = 2 u N m)", learner=1)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "u (torque = 2 u N m)" and "learner 1" in ax.get_title()
    plt.close(fig)
