"""The safety stage: a filter between the law's moves and the vehicles.

``none`` (the default) passes the law's moves through unchanged.
"""

from ..options import Registry
from .identity import NoFilter

__all__ = ["NoFilter", "SAFETY_FILTERS"]

#: The registered safety filters.
SAFETY_FILTERS = Registry("safety", default="none")
SAFETY_FILTERS.register(NoFilter)
