"""Options shared by several vehicle models (declared once, so each has one flag and one column)."""

from __future__ import annotations

from ..options import Option

__all__ = ["TIME_STEP"]

#: The time of one step. The law's step size ``lambda`` is a distance per step, so the
#: velocity it asks for is ``lambda / time_step``; speeds, turn rates and accelerations of
#: the vehicles are per this time unit (one step by default).
TIME_STEP = Option(
    "time_step",
    float,
    1.0,
    "time of one step (vehicle speeds are distances per this time)",
    low=0.0,
    low_open=True,
)
