"""scripts/leaderboard.py with level-specific model folders: a model whose config names level 2 runs there only."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

from agents.policies.model_files import MlpPolicy, save_mlp_policy
from redundant_avoid_env.vector_env import RedundantAvoidVectorEnv

ROOT = Path(__file__).resolve().parents[3]


def _leaderboard():
    spec = importlib.util.spec_from_file_location("leaderboard", ROOT / "scripts" / "leaderboard.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _level2_model(folder: Path) -> Path:
    from redundant_avoid_env import LEVELS

    kwargs = {"action_mode": "residual", **LEVELS["RedundantAvoidLevel2-v0"].kwargs}
    venv = RedundantAvoidVectorEnv(num_envs=1, **kwargs)
    obs_dim = venv.single_observation_space.shape[0]
    venv.close()
    rng = np.random.default_rng(0)
    # A tiny network with a zero output layer: the residual is 0, so it acts as the baseline controller.
    policy = MlpPolicy(weights=[rng.normal(size=(8, obs_dim)).astype(np.float32), np.zeros((6, 8), np.float32)],
                       biases=[np.zeros(8, np.float32), np.zeros(6, np.float32)])
    return save_mlp_policy(folder, policy, {"action_mode": "residual", "n_obstacles": kwargs["n_obstacles"]},
                           trained_by="test", source="test", env_id="RedundantAvoidLevel2-v0")


def test_level_model_runs_on_its_level_only(tmp_path: Path) -> None:
    module = _leaderboard()
    from agents.evaluation import leaderboard

    model = str(_level2_model(tmp_path / "level2_model"))
    assert leaderboard.model_level(model) == "RedundantAvoidLevel2-v0" and leaderboard.model_level("baseline") is None
    out = tmp_path / "lb.json"
    assert module.main(["--episodes", "4", "--n-envs", "2", "--workers", "1", "--levels", "RedundantAvoidLevel1-v0",
                        "RedundantAvoidLevel2-v0", "--policies", "baseline", model, "--json", str(out)]) == 0
    cells = {(c["env_id"], Path(c["policy"]).name): c for c in json.loads(out.read_text())}
    skipped = cells[("RedundantAvoidLevel1-v0", "level2_model")]
    assert "record" not in skipped and "trained for level 2" in skipped["error"]
    ran = cells[("RedundantAvoidLevel2-v0", "level2_model")]
    assert ran["record"]["episodes"] == 4 and ran["policy_seconds_per_step"] > 0
    # A zero residual is the controller: the same episodes end as the baseline's.
    baseline = cells[("RedundantAvoidLevel2-v0", "baseline")]
    assert ran["record"]["success_rate"] == baseline["record"]["success_rate"]
    text = leaderboard.table(list(cells.values()))
    assert "| 1 | level2_model | n/a |" in text and "trained for level 2" in text


def test_default_policies_add_every_level_model() -> None:
    from agents.evaluation import leaderboard

    defaults = leaderboard.default_policies()
    assert defaults[:len(leaderboard.BASE_POLICIES)] == list(leaderboard.BASE_POLICIES)
    for config in (ROOT / "models").glob("*/config.json"):
        env_id = json.loads(config.read_text()).get("env_id")
        if env_id not in (None, "RedundantAvoid-v0"):
            assert f"models/{config.parent.name}" in defaults


def test_update_replaces_the_cells_run_and_keeps_the_others(tmp_path: Path) -> None:
    module = _leaderboard()
    out = tmp_path / "lb.json"
    old = [{"env_id": "RedundantAvoid-v0", "policy": "baseline", "error": "old level-0 cell"},
           {"env_id": "RedundantAvoidLevel3-v0", "policy": "random", "error": "old level-3 cell"},
           {"env_id": "RedundantAvoidLevel3-v0", "policy": "shield", "error": "kept"}]
    out.write_text(json.dumps(old))
    assert module.main(["--episodes", "2", "--n-envs", "2", "--workers", "1", "--levels", "RedundantAvoidLevel3-v0",
                        "RedundantAvoidLevel1-v0", "--policies", "random", "--json", str(out), "--update"]) == 0
    cells = json.loads(out.read_text())
    assert [(c["env_id"], c["policy"]) for c in cells] == [
        ("RedundantAvoid-v0", "baseline"), ("RedundantAvoidLevel1-v0", "random"), ("RedundantAvoidLevel3-v0", "random"),
        ("RedundantAvoidLevel3-v0", "shield")]
    assert cells[0]["error"] == "old level-0 cell" and cells[3]["error"] == "kept"
    assert cells[2]["record"]["episodes"] == 2 and cells[1]["record"]["config"]["env_id"] == "RedundantAvoidLevel1-v0"


def test_a_lone_cell_splits_its_episodes_over_the_workers_with_the_serial_outcomes() -> None:
    from agents.evaluation.leaderboard import run_cell

    serial = run_cell(("RedundantAvoidLevel1-v0", "shield", 24, 31337, 8))
    split = run_cell(("RedundantAvoidLevel1-v0", "shield", 24, 31337, 8, 2))
    assert split["record"]["config"]["workers"] == 2 and serial["record"]["config"]["workers"] == 1
    for key in ("episodes", "success_rate", "collision_rate", "table", "mean_steps_to_goal", "mean_path_length"):
        assert split["record"][key] == serial["record"][key], key
    # The forked workers' predict time reaches the parent: a split cell is timed like a serial one.
    # (Without the shared counters the parent's clock stays at 0; no timing ratio is asserted.)
    assert split["policy_seconds_per_step"] > 0 and serial["policy_seconds_per_step"] > 0
