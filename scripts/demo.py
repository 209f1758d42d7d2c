#!/usr/bin/env python
"""Demo: the analytic null-space controller on every scenario of the report, a metrics table and one video.

    python scripts/demo.py                 # table on stdout, videos/moving_crossing_baseline_ep0.mp4 and .gif
    python scripts/demo.py --out /tmp/v    # elsewhere
    python scripts/demo.py --no-video      # table only

A front end of ``agents.cli.demo_main`` (the same as ``redundant-avoid demo ...``);
``--help`` lists every option.
"""

import sys

from agents.cli import demo_main

if __name__ == "__main__":
    sys.exit(demo_main())
