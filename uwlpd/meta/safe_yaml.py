"""Reading metadata YAML (trial.yaml) with limits: a hostile or broken file is a clear error.

:class:`LimitedSafeLoader` is PyYAML's pure-Python ``SafeLoader`` (only plain data: mappings,
lists, strings, numbers, booleans, null, timestamps) with these limits, each a
:class:`~uwlpd.errors.MetadataError` naming the file, the line and the field:

- the file is at most :data:`MAX_YAML_BYTES` bytes of UTF-8;
- mappings and lists nest at most :data:`MAX_DEPTH` deep (PyYAML composes recursively, so 5000
  levels would otherwise end in a ``RecursionError``);
- a string is at most :data:`MAX_STRING_CHARS` characters, a number at most
  :data:`MAX_NUMBER_CHARS` (Python refuses to convert integers of more than 4300 digits);
- a key may appear once in a mapping (PyYAML keeps the last one silently);
- no anchors or aliases (``&a`` / ``*a``): a few lines of aliases can expand to billions of
  values when the mapping is validated.
"""

from __future__ import annotations

from typing import Any

import yaml
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, Node, ScalarNode

from uwlpd.errors import MetadataError

MAX_YAML_BYTES = 1 << 20
"""Largest metadata file, bytes (1 MiB; a trial.yaml is about 1 KiB)."""
MAX_DEPTH = 32
"""Deepest nesting of mappings and lists (TrialMeta nests 3 deep)."""
MAX_STRING_CHARS = 65_536
"""Longest string, characters (a description of a few pages)."""
MAX_NUMBER_CHARS = 32
"""Longest number, characters: int64 needs 19 digits, a float 24 (``-2.2250738585072014e-308``)."""

_NUMBER_TAGS = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")
_MERGE_TAG = "tag:yaml.org,2002:merge"


class LimitedSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with the limits of this module; ``where`` names the file in messages."""

    where = "<yaml>"

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._path: list[str] = []

    def _fail(self, node_or_mark: Any, problem: str) -> MetadataError:
        mark = getattr(node_or_mark, "start_mark", node_or_mark)
        parts = [p for p in self._path if p != "(document)"]
        if len(parts) > 6:
            parts = [*parts[:3], f"<{len(parts) - 5} levels>", *parts[-2:]]
        field = ".".join(parts) or "(top level)"
        return MetadataError(f"{self.where} line {mark.line + 1}, {field}: {problem}")

    def compose_node(self, parent: Node | None, index: Any) -> Node | None:
        event = self.peek_event()  # type: ignore[no-untyped-call]
        self._path.append(_label(parent, index))
        try:
            if isinstance(event, AliasEvent) or getattr(event, "anchor", None) is not None:
                raise self._fail(event, "anchors and aliases (&name, *name) are not allowed in metadata YAML")
            if len(self._path) > MAX_DEPTH + 1:
                raise self._fail(event, f"nested more than {MAX_DEPTH} levels deep")
            node = super().compose_node(parent, index)
            if isinstance(node, ScalarNode):
                self._check_scalar(node)
            return node
        finally:
            self._path.pop()

    def _check_scalar(self, node: ScalarNode) -> None:
        if node.tag in _NUMBER_TAGS and len(node.value) > MAX_NUMBER_CHARS:
            raise self._fail(node, f"a number of {len(node.value)} characters; at most {MAX_NUMBER_CHARS} are read")
        if len(node.value) > MAX_STRING_CHARS:
            raise self._fail(node, f"a string of {len(node.value):,} characters; at most {MAX_STRING_CHARS:,}")

    def construct_mapping(self, node: MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _value in node.value if isinstance(node, MappingNode) else ():
            if key_node.tag == _MERGE_TAG:
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:
                raise MetadataError(f"{self.where} line {key_node.start_mark.line + 1}: a key that is a list or "
                                    "mapping") from None
            line = key_node.start_mark.line + 1
            if first is not None:
                raise MetadataError(f"{self.where} line {line}: duplicate key {key!r} (first at line {first}); "
                                    "a key may appear once")
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


def _label(parent: Node | None, index: Any) -> str:
    if isinstance(index, ScalarNode):
        return str(index.value)[:40]
    if isinstance(index, int):
        return f"[{index}]"
    return "(key)" if isinstance(parent, MappingNode) else "(document)"


def load_yaml(data: bytes, where: str) -> Any:
    """Parse metadata YAML with the limits of :class:`LimitedSafeLoader`.

    Args:
        data: the file's bytes (UTF-8).
        where: the file, for messages.

    Raises:
        MetadataError: not UTF-8, not valid YAML, or past a limit; naming ``where``.
    """
    if len(data) > MAX_YAML_BYTES:
        raise MetadataError(f"{where}: larger than {MAX_YAML_BYTES:,} bytes, the limit for a metadata file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MetadataError(f"{where}: not UTF-8 text (byte {exc.start})") from None
    loader = LimitedSafeLoader(text)
    loader.where = where
    try:
        return loader.get_single_data()
    except MetadataError:
        raise
    except yaml.YAMLError as exc:
        raise MetadataError(f"{where}: not valid YAML ({exc})") from None
    except (ValueError, OverflowError) as exc:  # e.g. a timestamp 2024-13-45
        raise MetadataError(f"{where}: a value that cannot be read ({exc})") from None
    finally:
        loader.dispose()
