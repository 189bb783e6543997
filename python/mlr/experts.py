"""Experts for `mlr collect` and `mlr evaluate`: the one loader of ``module:function``
specs, the one calling convention, and small scripted experts for classic gymnasium tasks.

An expert is a callable giving the action for the present moment. It is called as
``expert(env)`` (it reads the environment's true state, like the forklift's), as
``expert(env, observation)``, or as ``expert(observation)`` when its only parameter is
named ``observation`` or ``obs`` (it sees what a policy would see).

The scripted experts below read the observation only. Each docstring gives its return
over seeds 0..19 on gymnasium 1.4.0, measured with `measure` (mean ± standard deviation).
"""

from __future__ import annotations

import importlib
import inspect
import math
from typing import Callable

import numpy as np

__all__ = ["SUGGESTED", "cartpole", "expert_caller", "expert_name", "load_expert", "measure", "mountain_car",
           "mountain_car_continuous", "pendulum"]

# which expert to name for which environment, for messages
SUGGESTED = {
    "CartPole-v1": "mlr.experts:cartpole",
    "Pendulum-v1": "mlr.experts:pendulum",
    "MountainCarContinuous-v0": "mlr.experts:mountain_car_continuous",
    "MountainCar-v0": "mlr.experts:mountain_car",
}


# ---- the loader and the calling convention ----

def load_expert(spec: str):
    """The expert named by ``module:function`` (the function itself) or
    ``module:Class`` (an instance, made with no arguments); dots after the colon reach
    attributes (``module:Class.method``). Raises ValueError saying what was expected and
    what came."""
    if not isinstance(spec, str) or spec.count(":") != 1 or not all(spec.split(":")):
        raise ValueError(f"expert: expected module:function or module:Class, such as mlr.experts:cartpole, "
                         f"got {spec!r}")
    module_name, attribute = spec.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise ValueError(f"expert {spec!r}: cannot import module {module_name!r} ({e})") from None
    value = module
    for part in attribute.split("."):
        if not hasattr(value, part):
            names = sorted(n for n in dir(value) if not n.startswith("_") and callable(getattr(value, n)))
            raise ValueError(f"expert {spec!r}: {value.__name__ if value is module else attribute!r} has no "
                             f"attribute {part!r} (callables there: {', '.join(names[:12]) or 'none'})")
        value = getattr(value, part)
    if inspect.isclass(value):
        try:
            value = value()
        except TypeError as e:
            raise ValueError(f"expert {spec!r}: a class is made with no arguments, but {attribute}() failed: {e}; "
                             f"name a function that builds it instead") from None
    if not callable(value):
        raise ValueError(f"expert {spec!r}: expected a function, a class or a callable object, "
                         f"got a {type(value).__name__}")
    expert_caller(value)  # its signature is checked now, not at the first step
    return value


def expert_caller(expert: Callable) -> Callable:
    """The expert as a callable (env, observation) -> action, under the calling
    convention above. Raises ValueError when the expert takes no argument or more than
    two."""
    try:
        parameters = [p for p in inspect.signature(expert).parameters.values()
                      if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty]
    except (TypeError, ValueError):  # a builtin without a signature: the documented default
        return lambda env, observation: expert(env)
    if len(parameters) == 2:
        return lambda env, observation: expert(env, observation)
    if len(parameters) == 1:
        if parameters[0].name in ("observation", "obs"):
            return lambda env, observation: expert(observation)
        return lambda env, observation: expert(env)
    raise ValueError(f"expert {expert_name(expert)}: expected a callable of (env), (env, observation) or "
                     f"(observation), got one of {len(parameters)} required arguments")


def expert_name(expert) -> str:
    """module:name of an expert (a function, or an instance's class), for recordings."""
    target = expert if inspect.isfunction(expert) or inspect.isclass(expert) else type(expert)
    return f"{target.__module__}:{target.__qualname__}"


def measure(env_id: str, expert: Callable, seeds=range(20)) -> np.ndarray:
    """The expert's return in each seed's episode of gymnasium.make(env_id)."""
    import gymnasium

    env = gymnasium.make(env_id)
    call = expert_caller(expert)
    returns = []
    for seed in seeds:
        observation, _ = env.reset(seed=int(seed))
        total, done = 0.0, False
        while not done:
            observation, reward, terminated, truncated, _ = env.step(call(env, observation))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return np.asarray(returns)


# ---- scripted experts ----

def cartpole(observation) -> int:
    """CartPole-v1: push towards where the pole falls, with a linear (LQR-like) rule on
    the pole's angle and angular velocity and a weak pull of the cart back to the centre.

    Return over seeds 0..19: 500.0 ± 0.0 (every episode reaches the 500-step limit).
    """
    x, x_dot, theta, theta_dot = (float(v) for v in np.asarray(observation).reshape(-1)[:4])
    # the cart terms have the sign LQR gives them: to move the cart left, first lean the
    # pole left by pushing right
    force = 10.0 * theta + 1.0 * theta_dot + 0.1 * x + 0.3 * x_dot
    return 1 if force > 0 else 0


def pendulum(observation) -> np.ndarray:
    """Pendulum-v1: pump energy until the swing reaches the top (the energy of
    theta_dot^2 / 2 + 15 cos(theta), 15 upright at rest, under the env's
    theta_ddot = 15 sin(theta) + 3 u), then balance with a PD rule near upright.

    Return over seeds 0..19: -137.5 ± 93.4 (from -0.4 when it starts near upright to
    -329.7 when it starts hanging nearly at rest and needs several swings).
    """
    cos_theta, sin_theta, theta_dot = (float(v) for v in np.asarray(observation).reshape(-1)[:3])
    theta = math.atan2(sin_theta, cos_theta)  # 0 upright
    if cos_theta > 0.85:
        torque = -(10.0 * theta + 2.0 * theta_dot)
    else:
        energy = 0.5 * theta_dot * theta_dot + 15.0 * cos_theta
        # dE/dt = 3 u theta_dot: push along the motion while short of the top's energy
        # (at rest, theta_dot = 0, the push is +2: it starts the swing)
        torque = 2.0 if (15.0 - energy) * theta_dot >= 0 else -2.0
    return np.asarray([min(2.0, max(-2.0, torque))], np.float32)


def mountain_car_continuous(observation) -> np.ndarray:
    """MountainCarContinuous-v0: push along the velocity (pumping energy into the
    swing), leftwards from rest.

    Return over seeds 0..19: 92.0 ± 0.3 (every episode reaches the flag; full force
    costs 0.1 a step).
    """
    velocity = float(np.asarray(observation).reshape(-1)[1])
    return np.asarray([1.0 if velocity > 0 else -1.0], np.float32)


def mountain_car(observation) -> int:
    """MountainCar-v0 (discrete): push right (2) when moving right, left (0) otherwise.

    Return over seeds 0..19: -124.0 ± 34.8 (every episode reaches the flag, in 86 to
    176 of the 200 steps allowed).
    """
    velocity = float(np.asarray(observation).reshape(-1)[1])
    return 2 if velocity > 0 else 0
