"""The predictive safety shield (redundant_avoid_env/safety.py, agents/policies/shield.py): its checks, its choices
against an
independent clearance reference (PlanarArm), its closed-loop effect, the training wrapper and shielded models."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from agents.policies.registry import resolve_policy
from agents.policies.shield import ENV_KWARGS, ShieldConfig, ShieldedPolicy
from agents.policies.shield_vec_env import ShieldedVecEnv
from redundant_avoid_env.arm import PlanarArm
from redundant_avoid_env.config import EnvConfig
from redundant_avoid_env.obstacles import advance_obstacles
from redundant_avoid_env.safety import candidate_spread, shield_commands
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

LEVEL2 = "RedundantAvoidLevel2-v0"


def _hold_or_stop_clearance(arm: PlanarArm, q, u, centers, velocities, radii, horizon, slope, half_width=15.0):
    """The shield's score of command ``u`` recomputed with numpy and the GTSAM-free arm reference (no keep-out)."""
    track = []
    c, v = centers[None], velocities[None]
    for _ in range(horizon):
        c, v = advance_obstacles(c, v, radii[None], half_width)
        track.append(c[0])
    scores = []
    for moving in (horizon, 1):
        low = np.inf
        for t in range(horizon):
            qt = q + min(t + 1, moving) * 0.2 * u
            clear = arm.clearances_batch(qt[None], track[t][None], radii[None]).min()
            low = min(low, clear + slope * t)
        scores.append(low)
    return max(scores)


def _shield(q, proposal, command, centers, velocities, radii, horizon=8, margin=0.3, slope=0.05):
    arm = PlanarArm()
    k = radii.shape[0]
    out, replaced = shield_commands(q[None], proposal[None], command[None], centers[None], velocities[None],
                                    radii[None], np.ones((1, k), bool), np.zeros((1, k)), arm.link_lengths, 0.2, 15.0,
                                    candidate_spread(q.size), horizon, margin, slope)
    return arm, out[0], bool(replaced[0])


def test_safe_proposal_passes_unchanged():
    q = np.zeros(6)
    proposal = np.full(6, 0.3)
    _, out, replaced = _shield(q, proposal, np.zeros(6), np.array([[10.0, -10.0]]), np.zeros((1, 2)), np.array([0.5]))
    assert not replaced
    np.testing.assert_array_equal(out, proposal)


def test_unsafe_proposal_is_replaced_by_a_safe_command_closest_to_it():
    # The arm points up (+y); a static obstacle just right of the upper links; the proposal swings the arm right.
    q = np.zeros(6)
    centers, velocities, radii = np.array([[1.6, 8.0]]), np.zeros((1, 2)), np.array([0.5])
    proposal = np.array([-1.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # negative base rotation turns the arm toward +x
    arm, out, replaced = _shield(q, proposal, np.zeros(6), centers, velocities, radii)
    before = _hold_or_stop_clearance(arm, q, proposal, centers, velocities, radii, 8, 0.05)
    after = _hold_or_stop_clearance(arm, q, out, centers, velocities, radii, 8, 0.05)
    assert before < 0.3 and replaced
    assert after >= 0.3 - 1e-9
    assert np.all(np.abs(out) <= 1.0)
    # The closest safe candidate: no safe candidate of the same set is nearer to the proposal.
    spread = candidate_spread(6)
    candidates = [proposal, np.zeros(6), np.zeros(6), 0.5 * proposal, *spread,
                  *np.clip(proposal + 0.5 * spread[:8], -1, 1)]
    safe = [c for c in candidates if _hold_or_stop_clearance(arm, q, c, centers, velocities, radii, 8, 0.05) >= 0.3]
    assert min(np.sum((c - proposal) ** 2) for c in safe) == pytest.approx(np.sum((out - proposal) ** 2))


def test_an_obstacle_running_at_a_still_arm_makes_the_shield_move_it():
    q = np.zeros(6)
    centers, velocities, radii = np.array([[1.8, 5.0]]), np.array([[-0.3, 0.0]]), np.array([0.5])
    arm, out, replaced = _shield(q, np.zeros(6), np.zeros(6), centers, velocities, radii)
    assert replaced and np.any(out != 0.0)
    assert (_hold_or_stop_clearance(arm, q, out, centers, velocities, radii, 8, 0.05)
            > _hold_or_stop_clearance(arm, q, np.zeros(6), centers, velocities, radii, 8, 0.05))


@pytest.mark.parametrize("name,value", [("horizon", 0), ("horizon", 51), ("horizon", 2.5), ("margin", -0.1),
                                        ("margin", float("nan")), ("slope", -1.0), ("n_commands", 4),
                                        ("inner_residual_scale", 0.0), ("seed", -1), ("horizon", True),
                                        ("inner_output", "torque")])
def test_bad_settings_are_rejected_naming_the_parameter(name, value):
    with pytest.raises(ValueError, match=name):
        ShieldConfig(**{name: value})


def test_proposal_reads_the_inner_action_as_a_residual_or_as_the_command():
    env = EnvConfig(**ENV_KWARGS)
    layout = env.observation_layout
    obs = np.zeros((1, layout.size), np.float32)
    obs[0, layout.slices["controller_command"]] = 0.4
    action = np.full((1, 6), 0.5, np.float32)
    residual = ShieldedPolicy(env, lambda o: action, ShieldConfig(inner_residual_scale=0.5))
    command = ShieldedPolicy(env, lambda o: action, ShieldConfig(inner_output="command"))
    np.testing.assert_allclose(residual.proposal(obs), 0.65)
    np.testing.assert_allclose(command.proposal(obs), 0.5)
    np.testing.assert_allclose(ShieldedPolicy(env).proposal(obs), 0.4)


def test_unknown_saved_settings_are_rejected():
    with pytest.raises(ValueError, match="unknown shield settings"):
        ShieldConfig.from_dict({"horizon": 8, "nonsense": 1})
    assert ShieldConfig.from_dict(ShieldConfig(horizon=5).to_dict()) == ShieldConfig(horizon=5)


def test_bad_observations_and_modes_are_rejected():
    policy = ShieldedPolicy(EnvConfig(**ENV_KWARGS))
    size = policy.layout.size
    with pytest.raises(ValueError, match="observations"):
        policy(np.zeros((2, size + 1), np.float32))
    bad = np.zeros((1, size), np.float32)
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="finite"):
        policy(bad)
    with pytest.raises(ValueError, match="residual"):
        ShieldedPolicy(EnvConfig(action_mode="joint_velocity"))


def test_shield_cuts_level2_collisions_and_is_deterministic():
    def run(policy_name: str, seed: int = 7) -> tuple[int, list[np.ndarray]]:
        resolved = resolve_policy(policy_name)
        env = gym.make_vec(LEVEL2, num_envs=20, vectorization_mode="vector_entry_point", **resolved.env_kwargs)
        predict = resolved.build(env)
        obs, _ = env.reset(seed=seed)
        collided = np.zeros(20, bool)
        done = np.zeros(20, bool)
        actions = []
        for _ in range(200):
            action = predict(obs)
            actions.append(action)
            obs, _, term, trunc, info = env.step(action)
            collided |= np.asarray(info["is_collision"]) & ~done
            done |= term | trunc
            if done.all():
                break
        env.close()
        return int(collided.sum()), actions

    baseline, _ = run("baseline")
    shielded, actions = run("shield")
    _, again = run("shield")
    assert baseline >= 4  # level 2 is hard for the controller alone
    assert shielded <= baseline // 4
    for a, b in zip(actions, again, strict=True):
        np.testing.assert_array_equal(a, b)


def test_shield_noise_is_the_controller_plus_seeded_noise_under_the_shield():
    env = RedundantAvoidVectorEnv(num_envs=8, **ENV_KWARGS, scenario="trap")
    obs, _ = env.reset(seed=3)
    quiet = resolve_policy("shield").build(env)(obs)
    noisy, same, other = (resolve_policy("shield_noise", seed).build(env)(obs) for seed in (5, 5, 6))
    env.close()
    np.testing.assert_array_equal(noisy, same)
    assert not np.allclose(noisy, quiet) and not np.allclose(noisy, other)
    # The shield's residual at scale 2 applies the controller + N(0, 0.5) * 0.5 where it is safe: ~0.125 per joint.
    assert 0.03 < float(np.std(noisy - quiet)) < 0.3


def test_training_wrapper_applies_the_shield(tmp_path):
    from redundant_avoid_env.sb3 import RedundantAvoidSB3VecEnv

    config = ShieldConfig()
    venv = ShieldedVecEnv(RedundantAvoidSB3VecEnv(num_envs=4, scenario="crowded", n_obstacles=5,
                                                  obstacle_speed_range=(0.05, 0.3), base_keepout=2.0, **ENV_KWARGS),
                          config)
    twin = RedundantAvoidVectorEnv(num_envs=4, scenario="crowded", n_obstacles=5, obstacle_speed_range=(0.05, 0.3),
                                   base_keepout=2.0, **ENV_KWARGS)
    venv.seed(3)
    obs = venv.reset()
    twin_obs, _ = twin.reset(seed=3)
    np.testing.assert_array_equal(obs, twin_obs)
    shield = ShieldedPolicy(twin, lambda o: np.ones((4, 6), np.float32), config)
    action = np.ones((4, 6), np.float32)
    for _ in range(10):
        obs, _, _, _ = venv.step(action)
        twin_obs, *_ = twin.step(shield(twin_obs))
        np.testing.assert_allclose(obs, twin_obs, atol=1e-6)
    venv.close()
    twin.close()


def test_a_model_trained_through_the_shield_is_deployed_under_it(tmp_path):
    from agents.training.train import main as train_main

    out = tmp_path / "run"
    train_main(["--env-id", LEVEL2, "--action-mode", "residual", "--shield", "--total-timesteps", "512",
                "--n-envs", "4", "--eval-freq", "0", "--checkpoint-freq", "0", "--no-progress-bar", "--verbose", "0",
                "--hp", "n_steps=64", "--hp", "batch_size=64", "--out", str(out)])
    config = json.loads((out / "config.json").read_text())
    assert config["env_wrapper"] == {"shield": ShieldConfig().to_dict()} and "shield" not in config
    resolved = resolve_policy(out)
    assert resolved.env_kwargs["residual_scale"] == 2.0
    env = gym.make_vec(LEVEL2, num_envs=2, vectorization_mode="vector_entry_point", **resolved.env_kwargs)
    predict = resolved.build(env)
    assert isinstance(predict, ShieldedPolicy)
    obs, _ = env.reset(seed=0)
    assert predict(obs).shape == (2, 6)
    env.close()
    with pytest.raises(SystemExit):
        train_main(["--action-mode", "joint_velocity", "--shield", "--total-timesteps", "512", "--out",
                    str(tmp_path / "bad")])


def test_a_direct_policy_trained_stochastic_through_the_shield_is_deployed_sampling(tmp_path):
    from agents.training.train import main as train_main

    out = tmp_path / "run"
    train_main(["--env-id", "RedundantAvoidLevel1-v0", "--action-mode", "residual", "--shield",
                "--shield-inner-output", "command", "--stochastic", "--total-timesteps", "512", "--n-envs", "4",
                "--eval-freq", "0", "--checkpoint-freq", "0", "--no-progress-bar", "--verbose", "0",
                "--hp", "n_steps=64", "--hp", "batch_size=64", "--out", str(out)])
    config = json.loads((out / "config.json").read_text())
    assert config["env_wrapper"]["shield"]["inner_output"] == "command" and config["deterministic"] is False
    assert len(config["action_std"]) == 6  # the Gaussian the final policy samples
    env = RedundantAvoidVectorEnv(num_envs=4, **resolve_policy(out).env_kwargs, scenario="trap")
    obs, _ = env.reset(seed=2)
    first, same, other = (resolve_policy(out, seed).build(env)(obs) for seed in (1, 1, 2))
    mean = resolve_policy(out, 1, deterministic=True).build(env)(obs)
    env.close()
    np.testing.assert_array_equal(first, same)
    assert not np.allclose(first, other) and not np.allclose(first, mean)
    # Resuming keeps the level, the shield and the sampling of the first run (none given again).
    train_main(["--resume", str(out / "model.zip"), "--total-timesteps", "1024", "--out", str(out),
                "--no-progress-bar", "--verbose", "0"])
    resumed = json.loads((out / "config.json").read_text())
    assert resumed["total_timesteps"] >= 1024 and resumed["env_id"] == "RedundantAvoidLevel1-v0"
    assert resumed["env_wrapper"] == config["env_wrapper"] and resumed["deterministic"] is False


def test_shielded_pickle_free_policies_need_neither_torch_nor_sb3():
    """A pickle-free policy, shielded or not, loads and acts with numpy and safetensors: resolving and running the
    shipped shielded route chooser imports neither torch nor Stable-Baselines3 (a fresh interpreter)."""
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys, numpy as np\n"
        "from agents.policies.registry import resolve_policy\n"
        "from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv\n"
        "from redundant_avoid_env import LEVELS\n"
        "r = resolve_policy('models/level1_route_choice_shielded', 0)\n"
        "venv = RedundantAvoidVectorEnv(num_envs=2, **{**r.env_kwargs, **LEVELS['RedundantAvoidLevel1-v0'].kwargs})\n"
        "obs, _ = venv.reset(seed=5000)\n"
        "action = r.build(venv)(obs)\n"
        "assert action.shape == (2, 6) and np.all(np.isfinite(action)), action\n"
        "print(sorted(m for m in ('torch', 'stable_baselines3') if m in sys.modules))\n"
        "from agents.policies.shield_vec_env import ShieldedVecEnv\n"
        "print('stable_baselines3' in sys.modules)\n"
    )
    root = Path(__file__).resolve().parents[3]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300,
                         cwd=root)
    assert out.stdout.splitlines() == ["[]", "True"], out.stdout + out.stderr


def _shield_by_its_definition(q, proposal, command, centers, velocities, radii, active, keepout, lengths,
                              max_joint_speed, half_width, spread, horizon, margin, slope):
    """``(commands, replaced, rows with no safe candidate)``: the module docstring's choice, every candidate fully
    scored (both continuations), on the compiled score pieces, so that a shortcut in the kernel's loop must choose
    exactly as this does."""
    from redundant_avoid_env.kernels import advance_obstacle
    from redundant_avoid_env.safety import _clearance_along

    n_rows, n = q.shape
    out, replaced, fallbacks = np.empty((n_rows, n)), np.zeros(n_rows, bool), 0
    qn, pos = np.empty(n), np.empty((n + 1, 2))
    for i in range(n_rows):
        track = np.empty((horizon, centers.shape[1], 2))
        for k in range(centers.shape[1]):
            cx, cy, vx, vy = (*centers[i, k], *velocities[i, k])
            for t in range(horizon):
                cx, cy, vx, vy = advance_obstacle(cx, cy, vx, vy, radii[i, k], half_width, keepout[i, k])
                track[t, k] = cx, cy

        def score(u, i=i, track=track):
            return max(_clearance_along(q[i], u, moving, track, radii[i], active[i], lengths, max_joint_speed, slope,
                                        qn, pos) for moving in (horizon, 1))

        p = np.clip(proposal[i], -1.0, 1.0)
        candidates = [p, command[i], np.zeros(n), 0.5 * p, *spread,
                      *(np.clip(p + 0.5 * s, -1.0, 1.0) for s in spread[:min(8, len(spread))])]
        scores = [score(u) for u in candidates]
        out[i] = p
        if scores[0] >= margin:
            continue
        replaced[i] = True
        safe = [(np.sum((u - p) ** 2), c) for c, (u, s) in enumerate(zip(candidates, scores, strict=True))
                if c and s >= margin]
        if safe:
            out[i] = candidates[min(safe)[1]]  # the closest; ties: the first
        else:
            best = max(range(len(candidates)), key=lambda c: (scores[c], -c))  # ties: the first
            out[i] = candidates[best]
            fallbacks += 1
    return out, replaced, fallbacks


def test_the_compiled_shield_chooses_as_its_definition_on_crowded_states():
    # Obstacles put on and near the arm's links, moving or static, many proposals unsafe: the kernel skips
    # scoring what cannot be chosen, and must still choose what the full definition chooses, bit for bit.
    rng = np.random.default_rng(11)
    arm, n_rows, k = PlanarArm(), 300, 3
    q = rng.uniform(-np.pi, np.pi, (n_rows, 6))
    joints = arm.joint_positions_batch(q)
    pick = rng.integers(1, joints.shape[1], (n_rows, k))
    centers = joints[np.arange(n_rows)[:, None], pick] + rng.normal(0.0, 2.5, (n_rows, k, 2))
    velocities = rng.uniform(-0.2, 0.2, (n_rows, k, 2)) * (rng.random((n_rows, k, 1)) < 0.7)
    radii, active = rng.uniform(0.3, 1.0, (n_rows, k)), rng.random((n_rows, k)) < 0.9
    radii = np.where(active, radii, 0.0)
    keepout = np.where(active, np.minimum(radii + 1.0, np.linalg.norm(centers, axis=-1)), 0.0)
    proposal, command = rng.uniform(-1.3, 1.3, (n_rows, 6)), rng.uniform(-1.0, 1.0, (n_rows, 6))
    spread = candidate_spread(6, 16)
    args = (q, proposal, command, centers, velocities, radii, active, keepout, arm.link_lengths, 0.2, 15.0, spread,
            8, 0.3, 0.05)
    out, replaced = shield_commands(*args)
    expected, expected_replaced, fallbacks = _shield_by_its_definition(*args)
    assert 30 < replaced.sum() < n_rows - 30 and fallbacks > 5  # passing, replaced and best-effort rows
    np.testing.assert_array_equal(replaced, expected_replaced)
    np.testing.assert_array_equal(out, expected)
