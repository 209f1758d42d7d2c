#!/usr/bin/env python
"""Each ControllerConfig switch against the default, on the strict protocol (static and moving obstacles).

    python scripts/ablation.py --episodes 2000 --seed 0 --markdown docs/figures/ablation.md

A front end of ``agents.cli.ablation_main`` (the same as ``redundant-avoid ablation ...``);
``--help`` lists every option.
"""

import sys

from agents.cli import ablation_main

if __name__ == "__main__":
    sys.exit(ablation_main())
