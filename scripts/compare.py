#!/usr/bin/env python
"""Several policies side by side on the same seeded episodes: a markdown table, JSON and a bar chart.

Example::

    python scripts/compare.py --policies baseline models/residual_ppo models/direct_ppo random \\
        --scenario random --protocol strict --moving --episodes 2000 --seed 123 \\
        --json docs/figures/compare.json --png docs/figures/compare.png

A front end of ``agents.cli.compare_main`` (the same as ``redundant-avoid compare ...``);
``--help`` lists every option.
"""

import sys

from agents.cli import compare_main

if __name__ == "__main__":
    sys.exit(compare_main())
