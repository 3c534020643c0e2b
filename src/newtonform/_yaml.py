"""Reading YAML input files with one-line errors (shared by formation, world and path files)."""

from __future__ import annotations

from pathlib import Path

from .exceptions import InputError

__all__ = ["read_yaml_file"]


def read_yaml_file(path, where: str, error: type[InputError] = InputError):
    """The parsed content of the YAML file ``path``; ``where`` names it in errors.

    Raises ``error`` (an :class:`~newtonform.exceptions.InputError`) with one line
    for a missing file, an unreadable or binary file, or invalid YAML.
    """
    import yaml

    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read {where}: {exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{where} is not valid YAML: {' '.join(str(exc).split())}") from None
