"""Reading YAML input files safely, with one-line errors (formation, world, path, sweep config).

Every input file goes through :func:`read_yaml_file`, which

- refuses a file larger than :data:`MAX_YAML_BYTES` before reading it whole;
- parses with PyYAML's C loader (``CSafeLoader``, from libyaml) when it is installed,
  the pure-Python ``SafeLoader`` otherwise (both build plain values only);
- refuses a mapping that repeats a key, naming the key and its line (YAML leaves a
  repeated key to the reader; PyYAML would keep the last value silently);
- refuses nesting deeper than :data:`MAX_YAML_DEPTH`, checked on the parsed node tree
  before any value is built (so no reader recurses without bound).
"""

from __future__ import annotations

from pathlib import Path

from .exceptions import InputError

__all__ = ["read_yaml_file", "parse_yaml", "MAX_YAML_BYTES", "MAX_YAML_DEPTH"]

#: Largest input file read, in bytes (16 MiB): far above any formation, world, path or
#: sweep config written by hand or generated for a large run.
MAX_YAML_BYTES = 16 * 1024 * 1024

#: Deepest nesting of lists and mappings in an input file. The deepest valid file
#: (a world: obstacles -> polygon -> vertices -> point) nests four levels.
MAX_YAML_DEPTH = 32


def _loader_class():
    import yaml

    return getattr(yaml, "CSafeLoader", None) or yaml.SafeLoader


def _check_tree(root, where: str, error: type[InputError]) -> None:
    """Refuse repeated keys and nesting deeper than :data:`MAX_YAML_DEPTH` (iteratively)."""
    import yaml

    seen: set[int] = set()
    stack = [(root, 1)]
    while stack:
        node, depth = stack.pop()
        if id(node) in seen:  # an alias: already checked, and not a deeper nesting of its own
            continue
        seen.add(id(node))
        if isinstance(node, yaml.ScalarNode):
            continue
        if depth > MAX_YAML_DEPTH:
            raise error(
                f"{where} nests lists or mappings deeper than {MAX_YAML_DEPTH} levels "
                f"(at line {node.start_mark.line + 1})"
            )
        if isinstance(node, yaml.MappingNode):
            keys: dict = {}
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
                    ident = (key.tag, key.value)
                    if ident in keys:
                        raise error(
                            f"{where} repeats the key {key.value!r} at line {key.start_mark.line + 1} "
                            f"(first at line {keys[ident]}); each key may appear once"
                        )
                    keys[ident] = key.start_mark.line + 1
                stack.append((key, depth + 1))
                stack.append((value, depth + 1))
        else:
            stack.extend((child, depth + 1) for child in node.value)


def parse_yaml(text: str, where: str, error: type[InputError] = InputError):
    """The content of the YAML document ``text``; errors are ``error`` naming ``where``."""
    import yaml

    loader = _loader_class()(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_tree(node, where, error)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise error(f"{where} is not valid YAML: {' '.join(str(exc).split())}") from None
    except RecursionError:  # the pure-Python composer on a deep nesting
        raise error(f"{where} nests lists or mappings deeper than {MAX_YAML_DEPTH} levels") from None
    finally:
        loader.dispose()


def read_yaml_file(path, where: str, error: type[InputError] = InputError):
    """The parsed content of the YAML file ``path``; ``where`` names it in errors.

    Raises ``error`` (an :class:`~newtonform.exceptions.InputError`) with one line
    for a missing file, an unreadable, binary or too large file, invalid YAML, a
    repeated key or too deep a nesting.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
    except FileNotFoundError:
        raise error(f"{where} does not exist") from None
    except IsADirectoryError:
        raise error(f"cannot read {where}: it is a directory") from None
    except OSError as exc:
        raise error(f"cannot read {where}: {exc.strerror or exc}") from None
    if len(raw) > MAX_YAML_BYTES:
        raise error(f"{where} is larger than the limit of {MAX_YAML_BYTES // 2**20} MiB for an input file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{where} is not UTF-8 text: {exc.reason} at byte {exc.start}") from None
    return parse_yaml(text, where, error)
