"""The leaderboard: every policy on every difficulty level, on the same seeded held-out episodes (the logic is
``agents.evaluation.leaderboard``; success and collisions with Wilson 95 % intervals, steps to goal, policy µs / step).

    python scripts/leaderboard.py --episodes 500 --seed 31337 --n-envs 50 --workers 2 \
        --json docs/figures/leaderboard.json --png docs/figures/leaderboard.png
"""

from __future__ import annotations

from agents.evaluation.leaderboard import leaderboard_main


def main(argv: list[str] | None = None) -> int:
    return leaderboard_main(argv, prog="leaderboard.py")


if __name__ == "__main__":
    raise SystemExit(main())
