"""The Gymnasium environment: the API contract, determinism, the reference policy against the
CLI's trace of the same part, and random actions that never leave the arm loaded."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import forcetrace.envs as fe  # noqa: E402  (after the optional import)
from forcetrace.envs.contour_trace import ContourTraceEnv  # noqa: E402
from forcetrace.errors import UsageError  # noqa: E402
from forcetrace.safety.monitor import DEFAULT_WATCHDOG_N  # noqa: E402
from forcetrace.units import ozf_to_newtons  # noqa: E402

FORCETRACE = Path(sys.executable).with_name("forcetrace")
pytestmark = pytest.mark.slow


def _episode(env, policy, *, seed: int, options=None, max_steps: int | None = None):
    """Run one episode; returns (observations, infos, terminated, truncated)."""
    observation, info = env.reset(seed=seed, options=options)
    observations, infos = [observation], [info]
    for _ in range(max_steps or 10 ** 6):
        observation, _, terminated, truncated, info = env.step(policy(observation))
        observations.append(observation)
        infos.append(info)
        if terminated or truncated:
            return observations, infos, terminated, truncated
    return observations, infos, False, False


def test_the_registered_env_passes_gymnasiums_checker_without_a_warning():
    env = gymnasium.make(fe.ENV_ID)  # a random part from the families, the table search
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_the_same_seed_and_actions_give_the_same_observations():
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.3, 0.3, size=(40, 2)).astype(np.float32)
    runs = []
    for _ in range(2):
        env = ContourTraceEnv(shape="square")
        observation, _ = env.reset(seed=3)
        observations = [observation]
        for action in actions:
            observations.append(env.step(action)[0])
        runs.append(np.array(observations))
        env.close()
    assert runs[0].shape == (41, 16)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_reference_policy_closes_an_unseen_part_within_0_1_mm_of_the_cli_trace(tmp_path):
    env = ContourTraceEnv()  # a random part at a random placement, paper profile
    _, infos, terminated, _ = _episode(env, fe.reference_policy(env), seed=11)
    final = infos[-1]
    assert terminated and final["closed"], final["message"]
    assert final["parked"] and final["coverage"] > 0.95
    part = tmp_path / "part.json"
    part.write_text(json.dumps(env.part.to_json_dict()))
    run = subprocess.run([str(FORCETRACE), "trace", "--shape", str(part), "--profile", "paper",
                          "--algorithm", "paper", "--seed", str(final["workstation_seed"]),
                          "--db", str(tmp_path / "lib.db"), "--json"],
                         capture_output=True, text=True, timeout=600)
    traced = json.loads(run.stdout.strip().splitlines()[-1])
    assert traced["closed"], traced["message"]
    assert abs(final["rms_error_mm"] - traced["rms_error_mm"]) <= 0.1, (final["rms_error_mm"], traced["rms_error_mm"])
    env.close()


def test_random_actions_never_leave_the_arm_loaded():
    env = ContourTraceEnv(shape="square", max_steps=150)
    rng = np.random.default_rng(5)
    watchdog = DEFAULT_WATCHDOG_N
    for episode in range(3):
        env.action_space.seed(int(rng.integers(1000)))
        observations, infos, terminated, truncated = _episode(env, lambda _o: env.action_space.sample(),
                                                              seed=episode)
        assert terminated or truncated
        assert infos[-1]["parked"], infos[-1]
        over = [np.linalg.norm(o[:3]) > watchdog for o in observations]
        assert not any(a and b for a, b in zip(over, over[1:])), "above the watchdog limit two steps running"
        tip_z = env._episode.io.kinematics.measure(env._ws.arm.joints())[2]
        assert tip_z > env.config.z_m + 0.02, f"not lifted after the episode: z {tip_z * 1e3:.1f} mm"
        f_now = env._ws.sensor.R_base_sensor @ env._ws.sensor.read().force
        assert np.hypot(*f_now[:2]) < float(ozf_to_newtons(2.0)), f"still pressing: {f_now} N"
    env.close()


def test_a_vector_of_two_async_envs_steps():
    envs = gymnasium.make_vec(fe.ENV_ID, num_envs=2, vectorization_mode="async", shape="square")
    observations, _ = envs.reset(seed=[1, 2])
    assert observations.shape == (2, 16)
    for _ in range(5):
        observations, rewards, terminated, truncated, _ = envs.step(np.zeros((2, 2), dtype=np.float32))
    assert np.all(np.isfinite(observations)) and rewards.shape == (2,)
    envs.close()


def test_discrete_paper_moves_trace_too():
    env = ContourTraceEnv(shape="square", discrete=True, max_steps=60)
    observation, _ = env.reset(seed=0)
    for _ in range(60):
        f = float(np.hypot(*observation[:2]))
        c = env.config
        move = 0 if c.f_band_low_n < f < c.f_jam_n else (1 if c.f_contact_min_n < f <= c.f_band_low_n else
                                                           (2 if f >= c.f_jam_n else 3))
        observation, _, terminated, truncated, info = env.step(move)
        if terminated or truncated:
            break
    assert info["points"] > 20 and not info["message"].startswith("stopped"), info
    env.close()


@pytest.mark.parametrize("kwargs, words", [
    ({"max_step_m": 0.002}, "max_step_m"), ({"render_mode": "human"}, "render_mode"),
    ({"algorithm_start": "nowhere"}, "algorithm_start"), ({"max_steps": 0}, "max_steps"),
])
def test_bad_settings_are_refused_with_what_is_valid(kwargs, words):
    with pytest.raises(UsageError, match=words):
        ContourTraceEnv(**kwargs)


def test_step_before_reset_and_non_finite_actions_are_refused():
    env = ContourTraceEnv(shape="square", max_steps=5)
    with pytest.raises(UsageError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(UsageError, match="finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    env.close()


def _gl_problem() -> str | None:
    from forcetrace.errors import RenderError
    from forcetrace.render import gl

    try:
        gl.open_context(16, 16).free()
    except RenderError as error:
        return str(error)
    return None


@pytest.mark.skipif(_gl_problem() is not None, reason=f"no OpenGL: {_gl_problem()}")
def test_rgb_array_renders_the_workstation_with_the_contour_so_far():
    env = ContourTraceEnv(shape="square", render_mode="rgb_array", render_size=(160, 120), max_steps=30)
    observation, _ = env.reset(seed=0)
    policy = fe.reference_policy(env)
    for _ in range(30):
        observation, *_ = env.step(policy(observation))
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5, "a blank picture"
    env.close()
