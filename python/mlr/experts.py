"""Experts for `mlr collect` and `mlr evaluate`: the one loader of ``module:function``
specs, the one calling convention, and small scripted experts for classic gymnasium tasks.

An expert is a callable giving the action for the present moment. It is called as
``expert(env)`` (it reads the environment's true state, like the forklift's), as
``expert(env, observation)``, or as ``expert(observation)`` when its only parameter is
named ``observation`` or ``obs`` (it sees what a policy would see).

The scripted experts below read the observation only. Each docstring gives its return
over seeds 0..19 on gymnasium 1.4.0, measured with `measure` (mean ± standard deviation).

Third-party benchmarks' own scripted experts, adapted: `metaworld` (Farama's Meta-World
3.x, its ``metaworld.policies``), with its 50 tasks registered as ``mlr/MetaWorld-<task>``
(``mlr/MetaWorld-push-v3``) when the package is installed: state observations, seeded by
reset(seed=...).
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import inspect
import math
from typing import Callable

import numpy as np

__all__ = ["METAWORLD_TASKS", "SUGGESTED", "cartpole", "expert_caller", "expert_name", "load_expert", "measure",
           "metaworld", "metaworld_env", "mountain_car", "mountain_car_continuous", "pendulum",
           "register_metaworld", "resolve_expert"]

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


def resolve_expert(env, expert, caller: str, **forklift_options):
    """The expert for `env` as collect and improve take it: a callable as it is, a
    ``module:function`` spec loaded, or None: the forklift's scripted expert (made with
    forklift_options; noise="demonstration" is the task's DEMONSTRATION_NOISE) for
    mlr/Forklift-v0, else a ValueError naming the suggested one."""
    if expert is None:
        from mlr.envs import ForkliftEnv, ForkliftExpert
        from mlr.envs.forklift import DEMONSTRATION_NOISE
        from mlr.evaluate import env_name

        if not isinstance(env.unwrapped, ForkliftEnv):
            hint = f"; mlr has {SUGGESTED[env_name(env)]}" if env_name(env) in SUGGESTED else ""
            raise ValueError(f"{caller}: expected an expert for {env_name(env)} (only the forklift has one built in"
                             f"{hint})")
        if forklift_options.get("noise") == "demonstration":
            forklift_options = dict(forklift_options, noise=DEMONSTRATION_NOISE[env.unwrapped.task])
        return ForkliftExpert(**forklift_options)
    if isinstance(expert, str):
        return load_expert(expert)
    return expert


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


# ---- Meta-World's own scripted policies ----

# Meta-World 3.x's MT50 tasks (metaworld.policies.ENV_POLICY_MAP's keys; a test checks
# that they agree), named here so that registering them does not import mujoco
METAWORLD_TASKS = (
    "assembly-v3", "basketball-v3", "bin-picking-v3", "box-close-v3", "button-press-topdown-v3",
    "button-press-topdown-wall-v3", "button-press-v3", "button-press-wall-v3", "coffee-button-v3",
    "coffee-pull-v3", "coffee-push-v3", "dial-turn-v3", "disassemble-v3", "door-close-v3", "door-lock-v3",
    "door-open-v3", "door-unlock-v3", "drawer-close-v3", "drawer-open-v3", "faucet-close-v3", "faucet-open-v3",
    "hammer-v3", "hand-insert-v3", "handle-press-side-v3", "handle-press-v3", "handle-pull-side-v3",
    "handle-pull-v3", "lever-pull-v3", "peg-insert-side-v3", "peg-unplug-side-v3", "pick-out-of-hole-v3",
    "pick-place-v3", "pick-place-wall-v3", "plate-slide-back-side-v3", "plate-slide-back-v3",
    "plate-slide-side-v3", "plate-slide-v3", "push-back-v3", "push-v3", "push-wall-v3", "reach-v3",
    "reach-wall-v3", "shelf-place-v3", "soccer-v3", "stick-pull-v3", "stick-push-v3", "sweep-into-v3",
    "sweep-v3", "window-close-v3", "window-open-v3",
)


def _metaworld_module():
    try:
        import metaworld as module
        import metaworld.policies  # noqa: F401
    except ImportError as e:
        raise ValueError(f"Meta-World is not installed ({e}): pip install metaworld") from None
    return module


@functools.lru_cache(maxsize=None)
def _seeded_wrapper():
    """The gymnasium wrapper class, made at first use (gymnasium stays out of `import mlr`)."""
    import gymnasium

    class MetaWorldSeeded(gymnasium.Wrapper):
        """A Meta-World task whose object and goal positions are drawn from the seed of
        reset(seed=...) (Meta-World's own envs ignore that seed and keep one draw); the
        episode ends at the first success when terminate_on_success, as Meta-World's
        own evaluation does."""

        def __init__(self, env, task: str, terminate_on_success: bool):
            super().__init__(env)
            self.task = task
            self.terminate_on_success = bool(terminate_on_success)

        def reset(self, *, seed=None, options=None):
            base = self.env.unwrapped
            if seed is not None:
                base.seed(int(seed))  # Meta-World's own seeding: its np_random and spaces
            base._freeze_rand_vec = False  # a new draw every reset ...
            base.seeded_rand_vec = True  # ... from the env's np_random, not numpy's global one
            return self.env.reset(options=options)

        def step(self, action):
            observation, reward, terminated, truncated, info = self.env.step(action)
            if self.terminate_on_success and float(info.get("success", 0.0)) > 0:
                terminated = True
            return observation, reward, terminated, truncated, info

    return MetaWorldSeeded


def metaworld_env(task: str = "push-v3", terminate_on_success: bool = True):
    """A Meta-World 3.x task (``push-v3``, one of METAWORLD_TASKS) with its goal in the
    observation (39 values: hand, gripper, objects, the previous frame's, the goal), its
    object and goal positions drawn from reset(seed=...), at most 500 steps, success in
    info["success"], ending at the first success (terminate_on_success). The entry point
    of ``mlr/MetaWorld-<task>``."""
    if task not in METAWORLD_TASKS:
        raise ValueError(f"metaworld_env: expected a Meta-World task such as push-v3, got {task!r}")
    module = _metaworld_module()
    env = module.env_dict.ALL_V3_ENVIRONMENTS_GOAL_OBSERVABLE[f"{task}-goal-observable"](seed=0)
    return _seeded_wrapper()(env, task, terminate_on_success)


def register_metaworld() -> None:
    """Registers ``mlr/MetaWorld-<task>`` for each of METAWORLD_TASKS (done on import
    when metaworld is installed)."""
    import gymnasium

    for task in METAWORLD_TASKS:
        env_id = f"mlr/MetaWorld-{task}"
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point="mlr.experts:metaworld_env", kwargs={"task": task},
                               disable_env_checker=True)  # its observations leave its declared bounds
        SUGGESTED[env_id] = "mlr.experts:metaworld"


def _metaworld_task(env) -> str:
    """The Meta-World task of an environment (any wrapper of one of its classes)."""
    module = _metaworld_module()
    base = getattr(env, "unwrapped", env)
    name = _metaworld_names().get(type(base))
    if name is None:
        for task, cls in module.env_dict.ALL_V3_ENVIRONMENTS.items():
            if isinstance(base, cls):
                name = _metaworld_names()[type(base)] = task
                break
    if name is None:
        raise ValueError(f"mlr.experts:metaworld: expected a Meta-World 3.x environment, got "
                         f"{type(base).__name__}")
    return name


@functools.lru_cache(maxsize=None)
def _metaworld_names() -> dict:
    return {}


@functools.lru_cache(maxsize=None)
def _metaworld_policy(task: str):
    return _metaworld_module().policies.ENV_POLICY_MAP[task]()


def metaworld(env, observation) -> np.ndarray:
    """Meta-World's own scripted policy for the environment's task
    (``metaworld.policies.ENV_POLICY_MAP[task]().get_action``, written by Meta-World's
    authors), on the observation: delta hand position and grip effort, float32. Works
    for ``mlr/MetaWorld-<task>`` and Meta-World's own environments alike.

    Success over seeds 1000..1049 of ``mlr/MetaWorld-push-v3``: 50/50 (metaworld 3.1.1,
    mujoco 3.3.0; bench/improve_bench.py).
    """
    action = _metaworld_policy(_metaworld_task(env)).get_action(np.asarray(observation, np.float64))
    return np.asarray(action, np.float32)


if importlib.util.find_spec("metaworld") is not None:
    register_metaworld()
