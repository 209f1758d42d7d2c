#!/usr/bin/env python
"""Evaluate a policy on the report's scenarios and on the two random protocols; print the report's Table 1.

Examples::

    python scripts/evaluate.py --policy baseline --scenario random --protocol report --episodes 5000 --seed 0 \\
        --controller report --alpha 1.5 --json docs/figures/table1_report_alpha1.5.json
    python scripts/evaluate.py --scenario random --protocol strict --episodes 5000 --moving
    python scripts/evaluate.py --policy models/residual_ppo --protocol strict --moving --episodes 2000 --seed 123
    python scripts/evaluate.py --scenario all

What runs, and how the episodes are seeded: see ``agents.evaluation.harness`` (``evaluate()`` is the library call).

A front end of ``agents.cli.evaluate_main`` (the same as ``redundant-avoid evaluate ...``);
``--help`` lists every option.
"""

import sys

from agents.cli import evaluate_main

if __name__ == "__main__":
    sys.exit(evaluate_main())
