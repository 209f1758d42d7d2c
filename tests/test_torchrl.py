"""TorchRL (the dev extra) runs the env as any Gymnasium env: ``GymEnv`` by id, ``GymWrapper`` over the batched
env, TorchRL's ``check_env_specs`` and its info reader (``auto_register_info_dict``); and over the batched env it
records what it records over Gymnasium's own ``SyncVectorEnv`` of the same single envs."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402
from torchrl.envs import GymEnv, GymWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import redundant_avoid_env  # noqa: E402, F401  (registers the ids)
from redundant_avoid_env.config import scenario_code  # noqa: E402
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv  # noqa: E402

INFO_DTYPES = {"is_success": torch.bool, "collided": torch.bool, "goal_distance": torch.float64,
               "n_collisions": torch.int64, "scenario": torch.int64, "infeasible_draws": torch.int64,
               "controller_action": torch.float64}


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


@pytest.mark.parametrize("env_id", ["RedundantAvoid-v0", "RedundantAvoidLevel2-v0"])
def test_gym_env_by_id_with_its_info(env_id: str) -> None:
    # GymEnv passes frameskip, then retries without it on Python's TypeError wording.
    env = GymEnv(env_id)
    check_env_specs(env)
    env = env.auto_register_info_dict()
    env.set_seed(0)
    data = env.rollout(12)
    assert data.batch_size == (12,)
    for key, dtype in INFO_DTYPES.items():
        assert data["next", key].dtype == dtype, key
    code = scenario_code(gym.spec(env_id).kwargs.get("scenario", "random"))
    assert torch.all(data["next", "scenario"] == code)
    # The readings are the env's own: the goal distance falls as the arm moves, one step after another.
    assert torch.all(data["next", "goal_distance"] >= 0) and not torch.equal(data["next", "goal_distance"][:1],
                                                                             data["next", "goal_distance"][-1:])
    env.close()


def _rollout(env: Any, steps: int) -> Any:
    env.set_seed(3)
    torch.manual_seed(0)  # the random policy's actions
    return env.rollout(steps, break_when_any_done=False)


def _assert_same_rollout(ours: Any, theirs: Any) -> None:
    assert set(ours.keys(True, True)) == set(theirs.keys(True, True))
    for key in theirs.keys(True, True):
        assert ours[key].dtype == theirs[key].dtype, key
        torch.testing.assert_close(ours[key], theirs[key], rtol=0, atol=0, msg=str(key))


@pytest.mark.parametrize("mode", [AutoresetMode.DISABLED, AutoresetMode.SAME_STEP], ids=lambda m: m.name)
def test_gym_wrapper_over_the_batched_env_records_what_sync_vector_env_gives(mode: AutoresetMode) -> None:
    """TorchRL takes DISABLED (its preferred mode: it resets ended sub-envs itself) and SAME_STEP (it reads
    ``final_obs`` and ``final_info``); NEXT_STEP it refuses for any vector env."""
    n, limit = 3, 9
    kwargs = {"scenario": "crowded", "n_obstacles": 5, "obstacle_speed_range": (0.05, 0.3), "base_keepout": 2.0}
    ours = GymWrapper(RedundantAvoidVectorEnv(num_envs=n, max_episode_steps=limit, autoreset_mode=mode, **kwargs))
    theirs = GymWrapper(SyncVectorEnv([lambda: gym.make("RedundantAvoid-v0", max_episode_steps=limit, **kwargs)
                                       for _ in range(n)], autoreset_mode=mode))
    if mode == AutoresetMode.DISABLED:  # (SAME_STEP: GymWrapper registers its own final-observation reader)
        ours, theirs = ours.auto_register_info_dict(), theirs.auto_register_info_dict()
    check_env_specs(ours)
    check_env_specs(theirs)
    a, b = _rollout(ours, 25), _rollout(theirs, 25)
    assert a.batch_size == (n, 25)
    assert int(a["next", "done"].sum()) >= 2 * n  # through episode ends and restarts
    assert ("next", "is_success") in a.keys(True, True)
    _assert_same_rollout(a, b)
    ours.close()
    theirs.close()


def test_next_step_mode_is_refused_by_torchrl_as_for_any_vector_env() -> None:
    with pytest.raises(RuntimeError, match="auto-reset mode must be one of SAME_STEP or DISABLED"):
        GymWrapper(RedundantAvoidVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.NEXT_STEP))
