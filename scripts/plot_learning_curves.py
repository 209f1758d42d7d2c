#!/usr/bin/env python
"""Success and collision rate vs timesteps of several training runs on one figure (the README's learning curve).

    python scripts/plot_learning_curves.py models/residual_ppo models/direct_ppo --out docs/figures/learning_curve.png

A front end of ``agents.cli.plot_learning_curves_main`` (the same as ``redundant-avoid plot-learning-curves ...``);
``--help`` lists every option.
"""

import sys

from agents.cli import plot_learning_curves_main

if __name__ == "__main__":
    sys.exit(plot_learning_curves_main())
