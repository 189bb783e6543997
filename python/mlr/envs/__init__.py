"""Environments: the forklift warehouse of the paper's experiment.

Importing this package registers ``mlr/Forklift-v0`` with gymnasium::

    import gymnasium as gym
    import mlr.envs

    env = gym.make("mlr/Forklift-v0", task="route", width=160, height=120)
"""

import os

# llvmpipe (the software rasterizer behind OSMesa and EGL) draws on the calling thread:
# fastest for small frames, close for large ones, and safe in forked workers (its own
# threads would not survive a fork). Set LP_NUM_THREADS before importing to choose.
os.environ.setdefault("LP_NUM_THREADS", "0")

import gymnasium

from mlr.envs.forklift import ForkliftEnv, ForkliftExpert

__all__ = ["ForkliftEnv", "ForkliftExpert"]

if "mlr/Forklift-v0" not in gymnasium.registry:
    gymnasium.register(id="mlr/Forklift-v0", entry_point="mlr.envs.forklift:ForkliftEnv")
