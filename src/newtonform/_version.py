"""The installed version of newtonform (a module of its own, so that any module can read it)."""

from importlib.metadata import PackageNotFoundError, version

__all__ = ["__version__"]

try:
    __version__ = version("newtonform")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"
