"""mlr.envs.ForkliftEnv as a gymnasium environment: the checker, determinism (in one
process, after reset and across processes), vector environments, bad input, the
expert, and the registered id."""

import json
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mlr.envs
from mlr.envs import ForkliftEnv, ForkliftExpert


def small(**kw):
    return ForkliftEnv(width=64, height=48, **kw)


# the action space is the paper's units (m/s, rad/s, m), not normalised on purpose
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
@pytest.mark.parametrize("task", ["route", "pallet"])
def test_passes_the_gymnasium_checker(task):
    env = gym.make("mlr/Forklift-v0", task=task, width=64, height=48, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_spaces_follow_the_cpp_specs():
    env = small()
    obs, info = env.reset(seed=3)
    assert set(obs) == {"camera", "ir", "pose", "fork"}
    assert obs["camera"].shape == (48, 64, 3) and obs["camera"].dtype == np.uint8
    assert obs["ir"].dtype == np.float32 and obs["ir"].shape == (8,)
    assert env.observation_space.contains(obs)
    assert env.action_space.shape == (3,) and env.action_space.dtype == np.float32
    np.testing.assert_allclose(env.action_space.low, [-0.5, -1.0, 0.0])
    np.testing.assert_allclose(env.action_space.high, [1.5, 1.0, 1.5])
    assert info["seed"] == 3 and info["progress"] >= 0
    # the camera sees something: not one flat colour
    assert obs["camera"].reshape(-1, 3).std(axis=0).max() > 5


def test_registered_id_makes_the_environment():
    env = gym.make("mlr/Forklift-v0", width=32, height=24)
    obs, _ = env.reset(seed=0)
    assert obs["camera"].shape == (24, 32, 3)
    env.close()


def run_episode(env, seed, steps, actions):
    obs, _ = env.reset(seed=seed)
    frames = [obs]
    for k in range(steps):
        obs, reward, terminated, truncated, info = env.step(actions[k])
        frames.append(obs)
        if terminated or truncated:
            obs, _ = env.reset(seed=seed + 1000 + k)
    return frames


def digest(frames):
    import hashlib

    h = hashlib.sha256()
    for f in frames:
        for key in ("camera", "ir", "pose", "fork"):
            h.update(np.ascontiguousarray(f[key]).tobytes())
    return h.hexdigest()


ACTIONS = np.stack([np.full(1000, 0.9), 0.6 * np.sin(np.arange(1000) / 15.0), np.full(1000, 0.3)], 1).astype(np.float32)

CHILD = textwrap.dedent(
    """
    import sys, numpy as np
    sys.path.insert(0, sys.argv[1])
    from test_envs import small, run_episode, digest, ACTIONS
    print(digest(run_episode(small(), 11, 1000, ACTIONS)))
    """
)


def test_same_seed_and_actions_give_bit_identical_observations():
    env = small()
    a = digest(run_episode(env, 11, 1000, ACTIONS))
    b = digest(run_episode(env, 11, 1000, ACTIONS))  # after reset, same object
    assert a == b
    here = str(__import__("pathlib").Path(__file__).parent)
    fresh = subprocess.run([sys.executable, "-c", CHILD, here], capture_output=True, text=True, check=True)
    assert fresh.stdout.strip() == a  # a fresh process
    assert digest(run_episode(env, 12, 50, ACTIONS)) != digest(run_episode(env, 11, 50, ACTIONS))


def test_observations_are_fresh_arrays():
    env = small()
    first, _ = env.reset(seed=0)
    kept = first["camera"].copy()
    env.step(np.array([1.0, 0.0, 0.0], np.float32))
    np.testing.assert_array_equal(first["camera"], kept)  # not overwritten by the next step
    assert first["camera"].flags.owndata or first["camera"].base is not None


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(2, np.float32), "shape (3,)"),
        (np.zeros((1, 3), np.float32), "shape (3,)"),
        (np.array([0.0, np.nan, 0.0], np.float32), "finite"),
        (np.array(["a", "b", "c"]), "dtype"),
    ],
)
def test_bad_actions_are_value_errors(action, message):
    env = small()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        env.step(action)
    # the episode goes on
    env.step(np.zeros(3, np.float32))


def test_out_of_range_actions_are_clipped():
    a, b = small(), small()
    a.reset(seed=4)
    b.reset(seed=4)
    oa = a.step(np.array([9.0, -9.0, 9.0], np.float32))[0]
    ob = b.step(np.array([1.5, -1.0, 1.5], np.float32))[0]
    np.testing.assert_array_equal(oa["pose"], ob["pose"])
    np.testing.assert_array_equal(oa["fork"], ob["fork"])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"task": "fly"}, "unknown task 'fly'"),
        ({"width": 2}, "16 to 4096 pixels"),
        ({"preset": "cinema"}, "unknown preset"),
        ({"render_mode": "human"}, "render_mode"),
        ({"gl_backend": "vulkan"}, "unknown gl_backend"),
        ({"control_hz": 0}, "control_hz"),
        ({"pallets": 7}, "0 to 6 pallets"),
    ],
)
def test_bad_options_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ForkliftEnv(**kwargs)


def test_each_task_has_its_field_of_view():
    assert ForkliftEnv(camera=False).sim.vertical_fov == 1.0
    assert ForkliftEnv("pallet", camera=False).sim.vertical_fov == 1.6
    assert ForkliftEnv("pallet", camera=False, vertical_fov=1.2).sim.vertical_fov == 1.2
    with pytest.raises(ValueError, match="vertical_fov in \\(0.1, 3.0\\) rad"):
        ForkliftEnv(vertical_fov=5.0)


def test_the_paper_preset_is_900_by_700():
    env = ForkliftEnv(preset="paper")
    obs, _ = env.reset(seed=0)
    assert obs["camera"].shape == (700, 900, 3)


def test_the_expert_drives_the_route():
    env = small()
    expert = ForkliftExpert()
    obs, info = env.reset(seed=21)
    for _ in range(2000):
        obs, reward, terminated, truncated, info = env.step(expert(env))
        if terminated or truncated:
            break
    assert info["is_success"] and not info["collision"]
    assert info["progress"] >= 0.9 and info["route_distance"] < 1.0


def test_expert_noise_perturbs_within_the_action_space():
    expert = ForkliftExpert(noise=[0.2, 0.2, 0.0], seed=1)
    a = np.array([1.4, 0.95, 0.0], np.float32)
    noisy = np.stack([expert.perturb(a) for _ in range(200)])
    assert noisy.dtype == np.float32
    assert (noisy[:, 0] <= 1.5).all() and (noisy[:, 1] <= 1.0).all()
    assert noisy[:, 0].std() > 0.05 and (noisy[:, 2] == 0).all()
    with pytest.raises(ValueError, match="noise >= 0"):
        ForkliftExpert(noise=-1)


def test_sync_vector_env():
    envs = gym.vector.SyncVectorEnv([lambda: small() for _ in range(2)])
    obs, _ = envs.reset(seed=[1, 2])
    assert obs["camera"].shape == (2, 48, 64, 3)
    for _ in range(5):
        obs, reward, terminated, truncated, info = envs.step(np.tile([[1.0, 0.0, 0.0]], (2, 1)).astype(np.float32))
    assert not np.array_equal(obs["pose"][0], obs["pose"][1])
    envs.close()


@pytest.mark.parametrize("context", ["spawn", "forkserver"])
def test_async_vector_env(context):
    # this process has drawn frames already: workers must not be plain forks of it
    small().reset(seed=0)
    envs = gym.vector.AsyncVectorEnv([lambda: small() for _ in range(2)], context=context)
    obs, _ = envs.reset(seed=[1, 2])
    ref = small()
    expected, _ = ref.reset(seed=1)
    np.testing.assert_array_equal(obs["camera"][0], expected["camera"])
    obs, *_ = envs.step(np.zeros((2, 3), np.float32))
    envs.close()


def test_async_vector_env_fork_after_drawing():
    # llvmpipe without threads (mlr.envs' default) survives a fork
    small().reset(seed=0)
    envs = gym.vector.AsyncVectorEnv([lambda: small() for _ in range(2)], context="fork")
    obs, _ = envs.reset(seed=[1, 2])
    assert obs["camera"].shape == (2, 48, 64, 3)
    envs.close()


def test_a_fork_with_llvmpipe_threads_is_an_error_not_a_hang():
    code = textwrap.dedent(
        """
        import os, sys
        os.environ["LP_NUM_THREADS"] = "2"
        from mlr.envs import ForkliftEnv
        ForkliftEnv(width=32, height=24).reset(seed=0)
        pid = os.fork()
        if pid == 0:
            try:
                ForkliftEnv(width=32, height=24).reset(seed=0)
                os._exit(3)
            except RuntimeError as e:
                print("child:", e, flush=True)
                os._exit(0)
        _, status = os.waitpid(pid, 0)
        sys.exit(os.waitstatus_to_exitcode(status))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "fork" in out.stdout and "LP_NUM_THREADS=0" in out.stdout


def test_async_vector_env_fork_from_a_fresh_process():
    # a parent that never drew a frame may fork its workers: contexts are made lazily
    code = textwrap.dedent(
        """
        import gymnasium as gym, numpy as np
        from mlr.envs import ForkliftEnv
        envs = gym.vector.AsyncVectorEnv([lambda: ForkliftEnv(width=32, height=24) for _ in range(2)], context="fork")
        obs, _ = envs.reset(seed=[0, 1])
        obs, *_ = envs.step(np.zeros((2, 3), np.float32))
        print(obs["camera"].shape)
        envs.close()
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "(2, 24, 32, 3)" in out.stdout


def test_render_map_shows_the_hall():
    env = small()
    env.reset(seed=0)
    image = env.render_map(200, 200)
    assert image.shape == (200, 200, 3) and image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10


# -- scene variations ---------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
@pytest.mark.parametrize("task,variation", [("route", "box"), ("route", "dim"), ("pallet", "pallets_moved"),
                                            ("tour", "person")])
def test_a_varied_scene_passes_the_gymnasium_checker(task, variation):
    env = gym.make("mlr/Forklift-v0", task=task, width=64, height=48, render_mode="rgb_array", variation=variation)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("variation", [v for v in mlr.envs.forklift.VARIATIONS if v != "none"])
def test_a_variation_is_the_same_for_a_seed_and_changes_the_view(variation):
    env = small()
    first, info = env.reset(seed=5, options={"variation": variation})
    assert info["variation"] == variation
    described = env.sim.variation
    again, _ = env.reset(seed=5, options={"variation": variation})
    np.testing.assert_array_equal(first["camera"], again["camera"])
    assert env.sim.variation == described
    plain, info = env.reset(seed=5)
    assert info["variation"] == "none" and "obstacle_gap" not in info
    np.testing.assert_array_equal(plain["pose"], first["pose"])  # the start stays the seed's


def test_the_light_scales_the_image_and_an_obstacle_is_seen_and_measured():
    env = small()
    plain, _ = env.reset(seed=2)
    dim, _ = env.reset(seed=2, options={"variation": "dim"})
    gain = env.sim.variation["light"][0]
    assert 0.45 <= gain <= 0.7
    np.testing.assert_allclose(dim["camera"], np.minimum(255, plain["camera"] * gain + 0.5).astype(np.uint8), atol=1)
    obs, info = env.reset(seed=2, options={"variation": "person"})
    x, y = env.sim.variation["obstacle"]
    assert info["obstacle_gap"] > 1.0
    # 3 m before it on the route, facing it: it fills part of the view that the plain hall does not
    route = np.array(env.sim.route)

    def off(a, b):  # the obstacle's distance from the segment a-b
        t = np.clip(np.dot((x, y) - a, b - a) / np.dot(b - a, b - a), 0, 1)
        return np.linalg.norm(a + t * (b - a) - (x, y))

    seg = int(np.argmin([off(a, b) for a, b in zip(route[:-1], route[1:])]))
    d = (route[seg + 1] - route[seg]) / np.linalg.norm(route[seg + 1] - route[seg])
    pose = (x - 3.0 * d[0], y - 3.0 * d[1], float(np.arctan2(d[1], d[0])))
    seen = env.sim.place(pose)
    assert np.all(np.isfinite(seen["ir"]))
    env.reset(seed=2)
    unseen = env.sim.place(pose)
    changed = np.abs(seen["camera"].astype(int) - unseen["camera"].astype(int)).max(axis=2) > 10
    assert changed.mean() > 0.01
    assert seen["ir"][0] < unseen["ir"][0]  # the front ranger sees it


def test_bad_variations_are_refused_and_name_what_is_expected():
    with pytest.raises(ValueError, match="unknown variation 'fog': expected one of none, dim"):
        small(variation="fog")
    env = small()
    env.reset(seed=1, options={"variation": "box"})
    with pytest.raises(ValueError, match="unknown variation"):
        env.reset(seed=1, options={"variation": "boxes"})
    with pytest.raises(ValueError, match="expected a variation name"):
        env.reset(seed=1, options={"variation": 3})
    with pytest.raises(ValueError, match="unknown options \\['light'\\]"):
        env.reset(seed=1, options={"light": 0.5})
    with pytest.raises(ValueError, match="the 'pallet' task has none"):
        small(task="pallet").reset(seed=0, options={"variation": "box"})
    with pytest.raises(ValueError, match="would overlap"):
        env.sim.place(tuple(np.array(env.sim.variation.get("obstacle", (6.5, 10.0))).tolist()) + (0.0,))
