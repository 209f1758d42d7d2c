#!/usr/bin/env python
"""Demo: the baseline, the planner and the best learned policy side by side on the report's failure scenario
and on a level-1 episode; a video of each and a table with one line per episode.

    python scripts/demo.py                 # table on stdout, videos/demo_failure.mp4/.gif, demo_level1_seed5.*
    python scripts/demo.py --out /tmp/v    # elsewhere
    python scripts/demo.py --no-video      # table only

A front end of ``agents.cli.demo_main`` (the same as ``redundant-avoid demo ...``);
``--help`` lists every option.
"""

import sys

from agents.cli import demo_main

if __name__ == "__main__":
    sys.exit(demo_main())
