"""Safe YAML loading that remembers where every value came from.

Plain scalars follow the YAML 1.2 core schema rather than PyYAML's YAML 1.1 rules:
``1e-3``, ``5E+2``, ``.5``, ``+3.``, ``.inf`` and ``.nan`` are floats; only
``true``/``false`` (any of three casings) are booleans, so ``yes``/``no``/``on``/``off``
stay strings; integers are decimal (``007`` is 7), ``0x1F`` or ``0o17``, with optional
``_`` between digits; ``1:30`` and dates stay strings.

Values are built from the composed node graph by this module, never by a YAML
constructor, so only ``dict``/``list``/``str``/``int``/``float``/``bool``/``None`` come
out. Mapping keys are always ``str`` (the key as written), so in a key path a ``str`` is
a mapping key and an ``int`` a list index. Every problem raises
:class:`~eatrun.errors.ScenarioError` with file, line and column.
"""

from __future__ import annotations

import copy
import math
import os
import re
from collections.abc import Iterable
from typing import cast

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from eatrun.errors import ScenarioError

KeyPath = tuple[str | int, ...]
Override = tuple[tuple[str, ...], object, str]

OVERRIDE_FILE = "<--set>"
MAX_BYTES = 1024 * 1024
"""Largest scenario file (and ``--set`` value), bytes."""
MAX_NODES = 100_000
"""Most nodes a document may expand to (an alias counts again at each use)."""
MAX_DEPTH = 64
"""Deepest nesting of mappings and lists (a scenario needs 4)."""

_T = "tag:yaml.org,2002:"
_STR, _INT, _FLOAT, _BOOL, _NULL = (_T + t for t in ("str", "int", "float", "bool", "null"))
_ALLOWED_TAGS = {_STR, _INT, _FLOAT, _BOOL, _NULL, _T + "map", _T + "seq"}

_DIGITS = r"[0-9](?:_?[0-9])*"
_NULL_RE = re.compile(r"(?:~|null|Null|NULL|)\Z")
_BOOL_RE = re.compile(r"(?:true|True|TRUE|false|False|FALSE)\Z")
_INT_RE = re.compile(rf"(?:[-+]?{_DIGITS}|0x[0-9a-fA-F]+|0o[0-7]+)\Z")
_FLOAT_RE = re.compile(
    rf"""(?:[-+]?(?:{_DIGITS}\.(?:{_DIGITS})?|\.{_DIGITS})(?:[eE][-+]?{_DIGITS})?
        |[-+]?{_DIGITS}[eE][-+]?{_DIGITS}
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))\Z""",
    re.VERBOSE,
)
_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*\Z")


class ScenarioLoader(yaml.SafeLoader):
    """SafeLoader whose implicit scalar types are those of the YAML 1.2 core schema.

    Only the resolver table of this subclass is replaced; ``yaml.SafeLoader`` itself
    is left untouched. It is used only to compose nodes (see :func:`load_yaml_text`).
    """

    yaml_implicit_resolvers: dict[str | None, list[tuple[str, re.Pattern[str]]]] = {}

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.depth = 0

    def compose_node(self, parent: Node | None, index: object) -> Node | None:  # type: ignore[override]
        """Compose as PyYAML does, but refuse nesting deeper than :data:`MAX_DEPTH`.

        PyYAML's scanner takes time quadratic in the flow nesting depth (1.5 s for 1000
        levels) and its composer recurses once per level, so the depth is bounded here,
        before either matters.
        """
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH + 1:
                raise _TooDeep
            return cast(Node | None, super().compose_node(parent, index))
        finally:
            self.depth -= 1


class _TooDeep(Exception):
    """Raised by :meth:`ScenarioLoader.compose_node` past :data:`MAX_DEPTH` levels."""


for _tag, _regexp, _first in (
    (_NULL, _NULL_RE, ["~", "n", "N", ""]),
    (_BOOL, _BOOL_RE, list("tTfF")),
    (_INT, _INT_RE, list("-+0123456789")),
    (_FLOAT, _FLOAT_RE, list("-+0123456789.")),
):
    ScenarioLoader.add_implicit_resolver(_tag, _regexp, _first)
del _tag, _regexp, _first


def format_key(path: KeyPath) -> str:
    """Render a key path for messages: ``("path", "waypoints", 2)`` -> ``path.waypoints[2]``."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


class Locations:
    """Where each value of a loaded document came from.

    Parameters
    ----------
    file
        Name of the scenario file, used in error messages.

    Notes
    -----
    Positions are ``(line, col)``, both 1-based, of a node's *value*. Paths set by
    :func:`apply_overrides` are recorded as coming from ``<--set>`` together with the
    override text; that origin covers the whole subtree below the path.
    """

    def __init__(self, file: str) -> None:
        self.file = file
        self._positions: dict[KeyPath, tuple[int, int]] = {}
        self._overrides: dict[KeyPath, str] = {}

    def record(self, path: KeyPath, line: int, col: int) -> None:
        """Remember that the value at ``path`` starts at ``line``, ``col`` of :attr:`file`."""
        self._positions[path] = (line, col)

    def set_override(self, path: KeyPath, item: str) -> None:
        """Mark ``path`` and everything below it as set by the override ``item``."""
        for table in (self._positions, self._overrides):
            for known in [p for p in table if p[: len(path)] == path]:
                del table[known]
        self._overrides[path] = item

    def _origin(self, path: KeyPath) -> tuple[int, int] | str | None:
        """Position (file) or override text of the longest known prefix of ``path``."""
        for end in range(len(path), -1, -1):
            prefix = path[:end]
            if prefix in self._overrides:
                return self._overrides[prefix]
            if prefix in self._positions:
                return self._positions[prefix]
        return None

    def lookup(self, path: KeyPath) -> tuple[int, int] | None:
        """Return ``(line, col)`` in :attr:`file` of the longest known prefix of ``path``.

        ``None`` if nothing is known (empty document) or if that prefix was set by an
        override, since it then has no position in the file.
        """
        origin = self._origin(path)
        return origin if isinstance(origin, tuple) else None

    def override_item(self, path: KeyPath) -> str | None:
        """Return the ``KEY=VALUE`` text that set ``path``, or ``None`` if it is from the file."""
        origin = self._origin(path)
        return origin if isinstance(origin, str) else None

    def where(self, path: KeyPath) -> tuple[str, int | None, int | None]:
        """Return ``(file, line, col)`` for an error about ``path``.

        ``file`` is ``"<--set>"`` (with no line or column) when an override set the value.
        """
        origin = self._origin(path)
        if isinstance(origin, str):
            return OVERRIDE_FILE, None, None
        return (self.file, *origin) if origin else (self.file, None, None)

    def error(self, path: KeyPath, message: str, allowed: str | None = None) -> ScenarioError:
        """Build a :class:`ScenarioError` about ``path``, located with :meth:`where`.

        For an overridden path the override text is appended to ``message``.
        """
        file, line, col = self.where(path)
        item = self.override_item(path)
        if item is not None:
            message += f" (from --set {item!r})"
        key = format_key(path) or None
        return ScenarioError(message, file, line, col, key=key, allowed=allowed)


def _short_tag(tag: str) -> str:
    return "!!" + tag[len(_T):] if tag.startswith(_T) else tag


def _to_int(text: str) -> int:
    return int(text, 16 if "x" in text else 8 if "o" in text else 10)


def _to_float(text: str) -> float:
    if _INT_RE.match(text):
        return float(_to_int(text))
    special = text.lstrip("+-").lower()
    if special == ".inf":
        return -math.inf if text.startswith("-") else math.inf
    return math.nan if special == ".nan" else float(text)


class _Builder:
    """Turns a composed node graph into plain Python values, recording positions."""

    def __init__(self, locs: Locations) -> None:
        self.locs = locs
        self.visited = 0
        self.active: set[int] = set()  # ids of the nodes being built, to catch alias cycles

    def fail(self, node: Node, message: str, path: KeyPath) -> ScenarioError:
        line, col = node.start_mark.line + 1, node.start_mark.column + 1
        return ScenarioError(message, self.locs.file, line, col, key=format_key(path) or None)

    def check_tag(self, node: Node, path: KeyPath) -> None:
        if node.tag not in _ALLOWED_TAGS:
            raise self.fail(node, f"tag '{_short_tag(node.tag)}' is not allowed", path)

    def build(self, node: Node, path: KeyPath) -> object:
        self.visited += 1
        if self.visited > MAX_NODES:
            raise self.fail(
                node, f"document expands to more than {MAX_NODES} nodes (YAML aliases count "
                "at each use)", path)
        if len(path) > MAX_DEPTH:
            raise self.fail(node, f"document is nested more than {MAX_DEPTH} levels deep", path[:3])
        self.check_tag(node, path)
        if id(node) in self.active:
            raise self.fail(node, "recursive YAML alias: a node contains itself", path)
        if path:
            self.locs.record(path, node.start_mark.line + 1, node.start_mark.column + 1)
        if isinstance(node, ScalarNode):
            return self.scalar(node, path)
        self.active.add(id(node))
        if isinstance(node, SequenceNode):
            value: object = [self.build(item, (*path, i)) for i, item in enumerate(node.value)]
        else:
            value = self.mapping(cast(MappingNode, node), path)
        self.active.discard(id(node))
        return value

    def scalar(self, node: ScalarNode, path: KeyPath) -> object:
        tag, text = node.tag, node.value
        if tag == _STR:
            try:
                text.encode("utf-8")
            except UnicodeEncodeError:
                raise self.fail(node, "text holds an escaped lone surrogate (\\ud800-\\udfff), "
                                "which is not a character", path) from None
            return text
        if tag == _NULL and _NULL_RE.match(text):
            return None
        if tag == _BOOL and _BOOL_RE.match(text):
            return text.lower() == "true"
        if tag == _INT and _INT_RE.match(text):
            return _to_int(text)
        if tag == _FLOAT and (_FLOAT_RE.match(text) or _INT_RE.match(text)):
            return _to_float(text)
        raise self.fail(node, f"{text!r} is not a valid {_short_tag(tag)}", path)

    def mapping(self, node: MappingNode, path: KeyPath) -> dict[str, object]:
        result: dict[str, object] = {}
        first_line: dict[str, int] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, ScalarNode):
                kind = "mapping" if isinstance(key_node, MappingNode) else "list"
                raise self.fail(key_node, f"a {kind} cannot be a mapping key", path)
            self.check_tag(key_node, path)
            key = key_node.value
            if key == "<<" and key_node.style is None:
                raise self.fail(key_node, "YAML merge keys (<<) are not supported; "
                                "write the keys out", path)
            if key in first_line:
                raise self.fail(key_node, f"duplicate key {key!r} (first defined at line "
                                f"{first_line[key]})", (*path, key))
            first_line[key] = key_node.start_mark.line + 1
            result[key] = self.build(value_node, (*path, key))
        return result


def _syntax_error(exc: yaml.YAMLError, text: str, file: str) -> ScenarioError:
    """Translate a PyYAML error into a located :class:`ScenarioError`."""
    if isinstance(exc, yaml.reader.ReaderError):
        line = text.count("\n", 0, exc.position) + 1
        col = exc.position - (text.rfind("\n", 0, exc.position) + 1) + 1
        return ScenarioError(f"YAML syntax error: character #x{exc.character:04x} is not allowed",
                             file, line, col)
    if not isinstance(exc, yaml.MarkedYAMLError) or exc.problem_mark is None:
        return ScenarioError(f"YAML syntax error: {exc}", file)
    mark, context_mark = exc.problem_mark, exc.context_mark
    if exc.problem == "but found another document":
        message = "more than one YAML document (a second '---'); a scenario file holds one"
    else:
        message = f"YAML syntax error: {exc.problem}"
        if exc.context and context_mark and context_mark.line != mark.line:
            message += f" ({exc.context} at line {context_mark.line + 1})"
    return ScenarioError(message, file, mark.line + 1, mark.column + 1)


def load_yaml_text(text: str, file: str) -> tuple[object, Locations]:
    """Parse one YAML document safely, recording where each value came from.

    Parameters
    ----------
    text
        The YAML source.
    file
        Name used in :class:`Locations` and error messages.

    Returns
    -------
    tuple[object, Locations]
        The plain-Python value (``None`` for an empty or comment-only document) and
        its locations. Values reached through an alias report the anchor's position.

    Raises
    ------
    ScenarioError
        On a syntax error, more than one document, a duplicate or non-scalar key, a
        merge key, a non-standard tag, more than :data:`MAX_NODES` nodes or nesting
        deeper than :data:`MAX_DEPTH`.
    """
    locs = Locations(file)
    try:
        loader = ScenarioLoader(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
        if node is None:
            return None, locs
        locs.record((), 1, 1)
        return _Builder(locs).build(node, ()), locs
    except yaml.YAMLError as exc:
        raise _syntax_error(exc, text, file) from None
    except (_TooDeep, RecursionError):
        raise ScenarioError(f"document is nested too deeply (more than {MAX_DEPTH} levels of mappings "
                            "and lists)", file) from None


_BOMS = ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"), (b"\xff\xfe", "UTF-16"),
         (b"\xfe\xff", "UTF-16"))


def read_scenario_text(path: str | os.PathLike[str]) -> str:
    """Read a scenario file: UTF-8 text (an optional BOM is dropped), at most :data:`MAX_BYTES`.

    The file is read once (so a pipe such as ``<(cat s.yaml)`` works) and never more than
    ``MAX_BYTES + 1`` bytes of it.

    Parameters
    ----------
    path
        The file.

    Returns
    -------
    str
        Its text.

    Raises
    ------
    ScenarioError
        If the file is missing, a directory, unreadable, too large, binary (NUL bytes, or
        UTF-16/UTF-32) or not UTF-8.
    """
    name = os.fspath(path)
    if os.path.isdir(name):
        raise ScenarioError("is a directory, not a scenario file", name)
    try:
        with open(name, "rb") as handle:
            size = os.fstat(handle.fileno()).st_size
            raw = handle.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError("file not found", name) from None
    except OSError as exc:
        raise ScenarioError(f"cannot read file: {exc.strerror or exc}", name) from None
    size = max(size, len(raw))
    if size > MAX_BYTES:
        raise ScenarioError(f"file is {size} bytes; scenario files are limited to 1 MiB", name)
    for bom, encoding in _BOMS:
        if raw.startswith(bom):
            raise ScenarioError(f"the file is {encoding} text; save it as UTF-8", name)
    if b"\0" in raw:
        raise ScenarioError("binary file (contains NUL bytes), not a YAML scenario", name)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        col = exc.start - (raw.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ScenarioError(f"not UTF-8 text: invalid byte 0x{raw[exc.start]:02x}",
                            name, line, col) from None


def load_yaml_file(path: str | os.PathLike[str]) -> tuple[object, Locations]:
    """Read a scenario file (:func:`read_scenario_text`) and load it like :func:`load_yaml_text`.

    Raises
    ------
    ScenarioError
        For everything :func:`read_scenario_text` and :func:`load_yaml_text` reject.
    """
    name = os.fspath(path)
    return load_yaml_text(read_scenario_text(name), name)


def parse_override(item: str) -> Override:
    """Parse a command-line override ``KEY=VALUE`` such as ``tracking.k_sigma=1e-3``.

    ``VALUE`` is read as YAML with the scenario rules, so ``{T_d: [0, 20]}`` is a mapping
    and an empty ``VALUE`` is ``None``.

    Returns
    -------
    tuple[tuple[str, ...], object, str]
        The key path, the value and ``item`` itself.

    Raises
    ------
    ScenarioError
        With ``file="<--set>"`` if there is no ``=``, the key is not a dotted name or
        the value is not valid YAML.
    """
    key, sep, text = item.partition("=")
    if len(item.encode("utf-8", "surrogatepass")) > MAX_BYTES:
        raise ScenarioError(f"override {item[:40]!r}... is longer than 1 MiB", OVERRIDE_FILE)
    if not sep:
        raise ScenarioError(f"expected KEY=VALUE, got {item!r}", OVERRIDE_FILE)
    if not _KEY_RE.match(key):
        raise ScenarioError(f"invalid key {key!r} in {item!r}", OVERRIDE_FILE,
                            allowed="dotted names such as tracking.k_sigma")
    try:
        value, _ = load_yaml_text(text, OVERRIDE_FILE)
    except ScenarioError as exc:
        raise ScenarioError(f"{exc.message} in {item!r}", OVERRIDE_FILE, key=key) from None
    return tuple(key.split(".")), value, item


def apply_overrides(
    data: dict[str, object], locs: Locations, overrides: Iterable[Override | str]
) -> dict[str, object]:
    """Return a deep copy of ``data`` with each override set at its key path.

    Parameters
    ----------
    data
        The loaded top-level mapping; it is not modified.
    locs
        Locations of ``data``; updated in place so that overridden paths (and the
        intermediate mappings an override had to create) report ``<--set>``.
    overrides
        Results of :func:`parse_override`, or raw ``KEY=VALUE`` strings to parse.
        Later overrides win.

    Raises
    ------
    ScenarioError
        If a parent of an override key exists and is not a mapping.
    """
    result = copy.deepcopy(data)
    for override in overrides:
        path, value, item = parse_override(override) if isinstance(override, str) else override
        target = result
        created: tuple[str, ...] | None = None  # first intermediate mapping this override made
        for depth, part in enumerate(path[:-1], start=1):
            if part not in target:
                target[part] = {}
                created = created or path[:depth]
            child = target[part]
            if not isinstance(child, dict):
                raise ScenarioError(
                    f"cannot apply {item!r}: {format_key(path[:depth])} is not a mapping "
                    f"(found {type(child).__name__})", OVERRIDE_FILE, key=format_key(path))
            target = child
        target[path[-1]] = copy.deepcopy(value)
        locs.set_override(created or path, item)
    return result
