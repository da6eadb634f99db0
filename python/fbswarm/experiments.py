"""Experiments behind the command line."""

from __future__ import annotations

import argparse

import numpy as np

from fbswarm._core import DEFAULT_STEPS, JointTrajectory, Robot, rollout

#: The default scenario (DESIGN §3): start and goal of the ``joint`` problem, t_f in s.
THETA0 = np.array([0.0, 0.5, 0.0, 1.0, 0.0, 0.5, 0.0])
THETAF = np.array([0.8, 0.9, -0.5, 1.4, 0.6, 0.9, 0.4])
TF = 10.0


def run_summary(args: argparse.Namespace) -> str:
    """The robot and a rollout of the straight (c = 0) path of the default ``joint`` scenario."""
    robot = Robot.load(args.config) if args.config else Robot.default()
    if robot.n != len(THETA0):
        raise ValueError(f"{args.config}: the default scenario needs a 7-joint robot, this one has {robot.n}")
    steps = DEFAULT_STEPS if args.steps is None else args.steps
    traj = JointTrajectory(robot, THETA0, THETAF, np.zeros((robot.n, 1)), TF)
    roll = rollout(robot, traj, steps=steps)
    lines = [
        repr(robot),
        f"joint scenario, straight path (c = 0), t_f = {TF:g} s, {steps} Magnus-6 steps",
        f"  theta0 = {np.array2string(THETA0, precision=3)} rad",
        f"  thetaf = {np.array2string(THETAF, precision=3)} rad",
        f"  base attitude change  {np.degrees(roll.attitude_change):10.4f} deg  (|dq_b| = {roll.attitude_error:.6e})",
        f"  base position change  {roll.position_change * 1e3:10.3f} mm",
        f"  end-effector travel   {np.linalg.norm(roll.ee_pos[-1] - roll.ee_pos[0]):10.4f} m",
    ]
    return "\n".join(lines)
