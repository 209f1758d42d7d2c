#!/usr/bin/env python
"""Record episodes of ``RedundantAvoid-v0`` as MP4 (libx264, yuv420p) and small GIFs; runs headless.

Examples::

    python scripts/record_video.py --scenario moving_crossing --policy baseline --out videos/
    python scripts/record_video.py --scenario random --policy random --episodes 3 --seed 7
    python scripts/record_video.py --scenario moving --policy models/residual_ppo
    # the README GIFs:
    python scripts/record_video.py --scenario all --policy baseline --out docs/gifs --no-mp4 --name "{scenario}"

A front end of ``agents.cli.record_video_main`` (the same as ``redundant-avoid record-video ...``);
``--help`` lists every option.
"""

import sys

from agents.cli import record_video_main

if __name__ == "__main__":
    sys.exit(record_video_main())
