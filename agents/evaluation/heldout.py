"""Held-out measurements on a level: a policy's success and collisions (Wilson 95 %), or the oracle's share
(``scripts/heldout_levels.py`` is its command line, :func:`heldout_main`).

With ``--workers W`` the sub-envs of ``evaluate(policy, episodes, seed, env_id=level, n_envs=...)`` are split into
``W`` contiguous groups, one process each (group ``g``: ``seed + g * n_envs / W``, ``n_envs / W`` sub-envs, the
policy's own seed kept): the same episodes as one run. ``--oracle`` runs the feasibility oracle on them instead;
``--same-as N`` checks that they are the first quotas of an ``N``-episode run; ``--groups G --only g`` runs one
group alone and ``--merge`` joins the groups' JSON files in group order.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from agents.evaluation.harness import evaluate
from agents.evaluation.reports import wilson_interval
from agents.policies.planner import certify_episodes, episode_instances, success_over_certified
from agents.policies.registry import resolve_policy
from redundant_avoid_env import LEVEL_IDS, LEVELS
from redundant_avoid_env.evaluation import episode_quota


def run_group(job: tuple[str, str, int, int, int, int, tuple[int, int]]) -> dict:
    """One contiguous group of sub-envs: ``(policy, env_id, episodes, seed, n_envs, policy_seed, row_window)`` ->
    per-episode success, collision and steps to goal. ``row_window``: the group's rows ``(first, of total)``, so
    that a sampled policy draws the noise it would in one process."""
    spec, env_id, episodes, seed, n_envs, policy_seed, window = job
    report = evaluate(resolve_policy(spec, policy_seed), episodes, seed, env_id=env_id, n_envs=n_envs,
                      row_window=window)
    (results,) = report.results.values()
    return {"success": results.success.tolist(), "collided": results.collided.tolist(),
            "steps_to_goal": results.steps_to_goal.tolist(), "seconds": report.record.get("total_seconds")}


def same_episodes(env_id: str, episodes: int, seed: int, n_envs: int, bigger: int) -> dict:
    """Whether the episodes of an ``episodes`` run are those of a ``bigger`` run's first quotas, and where."""
    kwargs = dict(LEVELS[env_id].kwargs)
    small = episode_instances(episodes, seed, kwargs, n_envs)
    big_quota = episode_quota(bigger, n_envs)
    small_quota = episode_quota(episodes, n_envs)
    offsets = np.concatenate(([0], np.cumsum(big_quota)[:-1]))
    index = np.concatenate([offsets[i] + np.arange(q) for i, q in enumerate(small_quota)])
    # The big run's sub-env i draws its episodes from the same generator as the small one's: compare the
    # small quota's instances with the big run's (drawn here only up to the small quota of each sub-env).
    big = episode_instances(bigger, seed, kwargs, n_envs) if bigger <= 20_000 else None
    same = big is not None and all(
        np.array_equal(a.q0, big[j].q0) and np.array_equal(a.centers, big[j].centers)
        and np.array_equal(a.velocities, big[j].velocities) and np.array_equal(a.goal, big[j].goal)
        for a, j in zip(small, index, strict=True))
    return {"bigger_run_episodes": bigger, "same_episodes": bool(same), "indices_in_bigger_run": index.tolist()}


def rate(count: int, n: int) -> dict:
    """``{"count", "rate", "ci95"}`` of ``count`` events in ``n`` episodes (Wilson 95 % interval)."""
    return {"count": int(count), "rate": count / n, "ci95": list(wilson_interval(int(count), n))}


def summarize(out: dict, success: np.ndarray, collided: np.ndarray, steps: np.ndarray) -> str:
    n = success.size
    out.update(success=rate(success.sum(), n), collisions=rate(collided.sum(), n),
               mean_steps_to_goal=float(steps[steps >= 0].mean()) if np.any(steps >= 0) else None,
               per_episode={"success": "".join("1" if s else "0" for s in success),
                            "collided": "".join("1" if c else "0" for c in collided),
                            "steps_to_goal": steps.tolist()})
    (s_lo, s_hi), (c_lo, c_hi) = out["success"]["ci95"], out["collisions"]["ci95"]
    return (f"{out['policy']} on {out['env_id']}, {n} episodes seed {out['seed']}: success "
            f"{100 * success.mean():.2f} % [{100 * s_lo:.2f}, {100 * s_hi:.2f}], collisions "
            f"{100 * collided.mean():.2f} % [{100 * c_lo:.2f}, {100 * c_hi:.2f}]")


def merge(paths: list[Path], json_path: Path | None, same_as: int | None, partial: bool = False,
          compare: list[Path] | None = None) -> int:
    """Join group files; with ``partial`` the contiguous groups ``0 … k-1`` found (sub-envs ``0 … k·per - 1``);
    ``compare``: full-run files of other policies on a bigger run, scored on the same episodes."""
    parts = sorted((json.loads(p.read_text()) for p in paths), key=lambda d: d["group"])
    first = parts[0]
    groups = [d["group"] for d in parts]
    prefix = 0
    while prefix < len(groups) and groups[prefix] == prefix:
        prefix += 1
    if groups != list(range(first["groups"])) and not (partial and prefix > 0):
        raise ValueError(f"--merge needs groups 0 … {first['groups'] - 1}, got {groups} (--partial: a prefix)")
    parts = parts[:prefix]
    out = {k: first[k] for k in ("env_id", "level_kwargs", "seed", "n_envs", "policy")}
    per = first["n_envs"] // first["groups"]
    out.update(episodes=sum(len(d["per_episode"]["success"]) for d in parts), groups=first["groups"],
               groups_done=prefix, sub_envs=[0, prefix * per], group_wall_seconds=[d["wall_seconds"] for d in parts],
               planned_episodes=first["episodes"])
    success = np.array([c == "1" for d in parts for c in d["per_episode"]["success"]])
    collided = np.array([c == "1" for d in parts for c in d["per_episode"]["collided"]])
    steps = np.array([v for d in parts for v in d["per_episode"]["steps_to_goal"]])
    line = summarize(out, success, collided, steps)
    if same_as is not None:
        check = same_episodes(out["env_id"], first["episodes"], out["seed"], out["n_envs"], same_as)
        quota = first["episodes"] // out["n_envs"]
        check["indices_in_bigger_run"] = check["indices_in_bigger_run"][: prefix * per * quota]
        out["same_as"] = check
        line += f"; episodes = the first quotas of a {same_as}-episode run: {check['same_episodes']}"
        for path in compare or []:
            other = json.loads(path.read_text())
            if other["episodes"] != same_as or other["seed"] != out["seed"] or other["env_id"] != out["env_id"]:
                raise ValueError(f"{path}: not a {same_as}-episode run of {out['env_id']} with seed {out['seed']}")
            index = check["indices_in_bigger_run"]
            s_other = np.array([other["per_episode"]["success"][i] == "1" for i in index])
            c_other = np.array([other["per_episode"]["collided"][i] == "1" for i in index])
            rec: dict = {"policy": other["policy"], "env_id": out["env_id"], "seed": out["seed"]}
            summarize(rec, s_other, c_other, np.full(s_other.size, -1))
            out.setdefault("same_episodes_others", {})[other["policy"]] = {
                k: rec[k] for k in ("success", "collisions")}
            line += (f"\n  {other['policy']} on the same {s_other.size} episodes: success "
                     f"{100 * rec['success']['rate']:.2f} % [{100 * rec['success']['ci95'][0]:.2f}, "
                     f"{100 * rec['success']['ci95'][1]:.2f}], collisions {100 * rec['collisions']['rate']:.2f} %")
    print(line)
    if json_path is not None:
        json_path.write_text(json.dumps(out, indent=1))
    return 0


def heldout_main(argv: list[str] | None = None, prog: str | None = None) -> int:
    """The command line of ``scripts/heldout_levels.py``."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", default="baseline")
    parser.add_argument("--env-id", default="RedundantAvoidLevel2-v0", choices=LEVEL_IDS)
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=31337)
    parser.add_argument("--n-envs", type=int, default=50)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--oracle", action="store_true", help="the feasibility oracle instead of a policy")
    parser.add_argument("--same-as", type=int, default=None, metavar="N")
    parser.add_argument("--groups", type=int, default=None, help="split the sub-envs into this many groups")
    parser.add_argument("--only", type=int, default=None, help="with --groups: run this group only")
    parser.add_argument("--merge", type=Path, nargs="+", default=None, help="join group files (see above)")
    parser.add_argument("--partial", action="store_true", help="--merge the groups 0 … k-1 that are there")
    parser.add_argument("--compare", type=Path, nargs="+", default=None,
                        help="with --merge --same-as N: N-episode files of other policies, scored on these episodes")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.merge is not None:
        return merge(args.merge, args.json, args.same_as, args.partial, args.compare)
    started = time.perf_counter()
    out: dict = {"env_id": args.env_id, "level_kwargs": {k: list(v) if isinstance(v, tuple) else v
                                                         for k, v in LEVELS[args.env_id].kwargs.items()},
                 "episodes": args.episodes, "seed": args.seed, "n_envs": args.n_envs, "workers": args.workers}
    if args.oracle:
        kwargs = {**LEVELS[args.env_id].kwargs, "max_episode_steps": LEVELS[args.env_id].max_episode_steps}
        certs = certify_episodes(args.episodes, args.seed, kwargs, n_envs=args.n_envs, workers=args.workers)
        summary = success_over_certified(np.zeros(len(certs), dtype=bool), certs)
        out["policy"] = "oracle"
        for key in ("certified", "certified_offline", "certified_closed_loop"):
            out[key] = rate(summary[key], args.episodes)
        out["uncertified_indices"] = [i for i, c in enumerate(certs) if not c.feasible]
        line = (f"oracle on {args.episodes} episodes: certified {summary['certified']} "
                f"({100 * summary['certified'] / args.episodes:.1f} % [{100 * out['certified']['ci95'][0]:.1f}, "
                f"{100 * out['certified']['ci95'][1]:.1f}]); offline plan {summary['certified_offline']}, "
                f"closed loop {summary['certified_closed_loop']}")
    else:
        w = args.workers
        groups = args.groups or w
        if args.n_envs % w or args.n_envs % groups or args.episodes % args.n_envs:
            raise ValueError("--n-envs must be a multiple of --workers and of --groups, and --episodes a multiple "
                             "of --n-envs")
        per = args.n_envs // groups
        jobs = [(args.policy, args.env_id, args.episodes // groups, args.seed + g * per, per, args.seed,
                 (g * per, args.n_envs)) for g in range(groups)]
        if args.only is not None:
            if not 0 <= args.only < groups:
                raise ValueError(f"--only must be in [0, {groups}), got {args.only}")
            jobs = [jobs[args.only]]
            out.update(group=args.only, groups=groups)
            w = 1
        if w == 1:
            parts = [run_group(job) for job in jobs]
        else:
            with ProcessPoolExecutor(w) as pool:
                parts = list(pool.map(run_group, jobs))
        success = np.concatenate([p["success"] for p in parts]).astype(bool)
        collided = np.concatenate([p["collided"] for p in parts]).astype(bool)
        steps = np.concatenate([p["steps_to_goal"] for p in parts]).astype(np.int64)
        out["policy"] = args.policy
        line = summarize(out, success, collided, steps)
    if args.same_as is not None:
        out["same_as"] = same_episodes(args.env_id, args.episodes, args.seed, args.n_envs, args.same_as)
        line += f"; episodes = the first quotas of a {args.same_as}-episode run: {out['same_as']['same_episodes']}"
    out["wall_seconds"] = time.perf_counter() - started
    print(line + f" ({out['wall_seconds']:.0f} s)")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1))
    return 0

