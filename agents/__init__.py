"""Policies for ``RedundantAvoid-v0``: the analytic baseline (:class:`NullSpacePolicy`) with SB3's ``predict``."""

from .baseline import NullSpacePolicy, settings_of

__all__ = ["NullSpacePolicy", "settings_of"]
