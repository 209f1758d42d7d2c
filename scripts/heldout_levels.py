"""Held-out measurements on a level: a policy's success and collisions (Wilson 95 %), split over processes by
contiguous sub-env groups (the same episodes as one run), or the oracle's certified share (the logic is
``agents.evaluation.heldout``).

    python scripts/heldout_levels.py --policy planner --env-id RedundantAvoidLevel2-v0 --episodes 2000 \
        --seed 31337 --n-envs 50 --workers 2 --same-as 10000 --json docs/figures/heldout_level2_planner.json
"""

from __future__ import annotations

from agents.evaluation.heldout import heldout_main


def main(argv: list[str] | None = None) -> int:
    return heldout_main(argv, prog="heldout_levels.py")


if __name__ == "__main__":
    raise SystemExit(main())
