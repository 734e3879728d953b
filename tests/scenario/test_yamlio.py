"""Tests of eatrun.scenario.yamlio: safe YAML loading with positions, and --set overrides."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

from eatrun.errors import ScenarioError
from eatrun.scenario.yamlio import (
    MAX_BYTES,
    MAX_NODES,
    Locations,
    apply_overrides,
    format_key,
    load_yaml_file,
    load_yaml_text,
    parse_override,
)

BOMB = 'a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]\n' + "".join(
    f"{n}: &{n} [{', '.join(['*' + p] * 10)}]\n" for p, n in zip("abcdefgh", "bcdefghi")
)


def _missing(tmp_path: Path) -> Path:
    return tmp_path / "nope.yaml"


def _directory(tmp_path: Path) -> Path:
    (tmp_path / "dir.yaml").mkdir()
    return tmp_path / "dir.yaml"


# (id, file content or a function making the path, message part, line, col)
MALFORMED: list[tuple[str, bytes | Callable[[Path], Path], str, int | None, int | None]] = [
    ("dup-top", b"a: 1\nb: 2\na: 3\n", "a: duplicate key 'a' (first defined at line 1)", 3, 1),
    ("dup-nested", b"tracking:\n  method: tt\n  k_sigma: 1\n  k_sigma: 2\n",
     "tracking.k_sigma: duplicate key 'k_sigma' (first defined at line 3)", 4, 3),
    ("dup-in-list", b"path:\n  waypoints:\n    - {x: 1, x: 2}\n",
     "path.waypoints[0].x: duplicate key 'x' (first defined at line 3)", 3, 14),
    ("dup-quoted", b"a: 1\n'a': 2\n", "duplicate key 'a'", 2, 1),
    ("tab", b"a:\n\tb: 1\n", "YAML syntax error: found character '\\t' that cannot start any token",
     2, 1),
    ("bad-indent", b"a:\n  b: 1\n c: 2\n", "YAML syntax error: expected <block end>", 3, 2),
    ("list-then-map", b"- a\nb: 1\n", "YAML syntax error: expected <block end>", 2, 1),
    ("colon-in-value", b"a: b: c\n", "mapping values are not allowed here", 1, 5),
    ("unclosed-flow", b"a: [1, 2\n", "YAML syntax error: expected ',' or ']'", 2, 1),
    ("unclosed-quote", b"a: 'x\n", "found unexpected end of stream", 2, 1),
    ("undefined-alias", b"a: *nope\n", "found undefined alias 'nope'", 1, 4),
    ("python-tag", b"a: !!python/object/apply:os.system ['echo hi']\n",
     "a: tag '!!python/object/apply:os.system' is not allowed", 1, 4),
    ("python-name", b"x:\n  y: !!python/name:os.system ''\n", "tag '!!python/name:os.system'",
     2, 6),
    ("local-tag", b"x: [1, !foo 2]\n", "x[1]: tag '!foo' is not allowed", 1, 8),
    ("tag-on-key", b"!!python/str k: 1\n", "tag '!!python/str' is not allowed", 1, 1),
    ("binary-tag", b"a: !!binary aGk=\n", "tag '!!binary' is not allowed", 1, 4),
    ("bad-int", b"n: !!int 1.5\n", "n: '1.5' is not a valid !!int", 1, 4),
    ("alias-bomb", BOMB.encode(), f"e[7][8][8][8][9]: document expands to more than {MAX_NODES} "
     "nodes", 1, 53),
    ("recursive-alias", b"a: &x [1, *x]\n", "recursive YAML alias", 1, 4),
    ("two-documents", b"a: 1\n---\nb: 2\n", "more than one YAML document", 2, 1),
    ("merge-key", b"base: &b {x: 1}\nother:\n  <<: *b\n", "merge keys (<<) are not supported",
     3, 3),
    ("map-key", b"? {a: 1}\n: 2\n", "a mapping cannot be a mapping key", 1, 3),
    ("list-key", b"{[1, 2]: x}\n", "a list cannot be a mapping key", 1, 2),
    ("control-char", b"a: \x07\n", "YAML syntax error: character #x0007 is not allowed", 1, 4),
    ("too-deep", b"[\n" * 3000, "document is nested too deeply", None, None),
    ("binary", b"a: 1\n\x00\x01\x02", "binary file", None, None),
    ("not-utf8", b"a: 1\nb: caf\xe9\n", "not UTF-8 text: invalid byte 0xe9", 2, 7),
    ("too-large", b"a: 1\n" + b"#" * MAX_BYTES,
     f"file is {MAX_BYTES + 5} bytes; scenario files are limited to 1 MiB", None, None),
    ("directory", _directory, "is a directory, not a scenario file", None, None),
    ("missing", _missing, "file not found", None, None),
]


@pytest.mark.parametrize(
    ("content", "message", "line", "col"), [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED]
)
def test_malformed_file(
    tmp_path: Path,
    content: bytes | Callable[[Path], Path],
    message: str,
    line: int | None,
    col: int | None,
) -> None:
    if isinstance(content, bytes):
        path = tmp_path / "scenario.yaml"
        path.write_bytes(content)
    else:
        path = content(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_yaml_file(path)
    err = info.value
    assert message in str(err)
    assert (err.file, err.line, err.col) == (str(path), line, col)
    if line is not None:
        assert str(err).startswith(f"{path}:{line}:{col}: ")


def test_aliases_within_limit_are_expanded_into_independent_copies() -> None:
    data, locs = load_yaml_text("base: &b {k: 1}\na: *b\nb: *b\n", "s.yaml")
    assert data == {"base": {"k": 1}, "a": {"k": 1}, "b": {"k": 1}}
    assert isinstance(data, dict)
    data["a"]["k"] = 2
    assert data["b"] == {"k": 1}
    assert locs.lookup(("b", "k")) == (1, 14)  # aliased values report the anchor's position


@pytest.mark.parametrize(
    ("text", "expected"),
    [("1e-3", 1e-3), ("5E+2", 500.0), ("-2.5e4", -25000.0), ("1E3", 1000.0), (".5", 0.5),
     ("+3.", 3.0), ("1.0", 1.0), ("-0.25", -0.25), ("1_000.5", 1000.5), (".5e-3", 5e-4),
     (".inf", math.inf), ("-.inf", -math.inf), ("+.INF", math.inf), ("!!float 1", 1.0),
     ("!!float 1e3", 1000.0)],
)
def test_floats(text: str, expected: float) -> None:
    value, _ = load_yaml_text(f"x: {text}\n", "s.yaml")
    assert isinstance(value, dict)
    assert type(value["x"]) is float and value["x"] == expected


def test_nan_is_float() -> None:
    value, _ = load_yaml_text("[.nan, .NaN]", "s.yaml")
    assert isinstance(value, list)
    assert all(isinstance(v, float) and math.isnan(v) for v in value)


@pytest.mark.parametrize(
    ("text", "expected"),
    [("0", 0), ("42", 42), ("-3", -3), ("+7", 7), ("007", 7), ("100_000", 100000),
     ("0x1F", 31), ("0o17", 15), ("!!int 5", 5)],
)
def test_integers_stay_int(text: str, expected: int) -> None:
    value, _ = load_yaml_text(f"x: {text}\n", "s.yaml")
    assert isinstance(value, dict)
    assert type(value["x"]) is int and value["x"] == expected


@pytest.mark.parametrize(
    "text",
    ["yes", "no", "on", "off", "Yes", "NO", "y", "n", "1:30", "2022-01-01", "1.0.0", "1e", "e3",
     "0b101", "=", "inf", "nan", "'1e-3'", "!!str 12"],
)
def test_strings_that_yaml_1_1_would_convert(text: str) -> None:
    value, _ = load_yaml_text(f"x: {text}\n", "s.yaml")
    assert isinstance(value, dict)
    assert type(value["x"]) is str


@pytest.mark.parametrize(
    ("text", "expected"),
    [("true", True), ("True", True), ("TRUE", True), ("false", False), ("False", False),
     ("FALSE", False), ("!!bool true", True), ("~", None), ("null", None), ("NULL", None),
     ("", None), ("!!null ''", None)],
)
def test_booleans_and_null(text: str, expected: object) -> None:
    value, _ = load_yaml_text(f"x: {text}\n", "s.yaml")
    assert value == {"x": expected}


def test_safeloader_itself_is_not_changed() -> None:
    load_yaml_text("x: 1\n", "s.yaml")
    assert yaml.safe_load("a: 1e-3") == {"a": "1e-3"}
    assert yaml.safe_load("a: yes") == {"a": True}


SCENARIO = """\
# a comment
tracking:
  method: ndeat
  k_sigma: 0.5
path:
  waypoints:
    - [0, 0, 1]
    - [1, 2, 3]
    - - 4
      - 5
  name: "loop"
"""


def test_positions_of_nested_maps_and_lists() -> None:
    data, locs = load_yaml_text(SCENARIO, "s.yaml")
    assert data == {
        "tracking": {"method": "ndeat", "k_sigma": 0.5},
        "path": {"waypoints": [[0, 0, 1], [1, 2, 3], [4, 5]], "name": "loop"},
    }
    assert locs.file == "s.yaml"
    assert locs.lookup(()) == (1, 1)
    assert locs.lookup(("tracking",)) == (3, 3)
    assert locs.lookup(("tracking", "method")) == (3, 11)
    assert locs.lookup(("tracking", "k_sigma")) == (4, 12)
    assert locs.lookup(("path", "waypoints")) == (7, 5)
    assert locs.lookup(("path", "waypoints", 0)) == (7, 7)
    assert locs.lookup(("path", "waypoints", 1, 2)) == (8, 14)
    assert locs.lookup(("path", "waypoints", 2, 0)) == (9, 9)
    assert locs.lookup(("path", "waypoints", 2, 1)) == (10, 9)
    assert locs.lookup(("path", "name")) == (11, 9)
    assert locs.where(("path", "name")) == ("s.yaml", 11, 9)


def test_lookup_falls_back_to_longest_known_prefix() -> None:
    _, locs = load_yaml_text(SCENARIO, "s.yaml")
    assert locs.lookup(("tracking", "a_rt")) == (3, 3)
    assert locs.lookup(("path", "waypoints", 7, 0)) == (7, 5)
    assert locs.lookup(("nothing", "here")) == (1, 1)
    err = locs.error(("tracking", "a_rt"), "missing key 'a_rt'", allowed="a number > 0")
    assert str(err) == "s.yaml:3:3: tracking.a_rt: missing key 'a_rt'; allowed: a number > 0"


def test_insertion_order_is_kept() -> None:
    data, _ = load_yaml_text("z: 1\na: 2\nm: 3\n", "s.yaml")
    assert isinstance(data, dict)
    assert list(data) == ["z", "a", "m"]


def test_keys_are_strings_as_written() -> None:
    data, _ = load_yaml_text("1: a\ntrue: b\n1.50: c\n", "s.yaml")
    assert data == {"1": "a", "true": "b", "1.50": "c"}


@pytest.mark.parametrize("text", ["", "\n\n", "# only\n# comments\n"])
def test_empty_documents_give_none(tmp_path: Path, text: str) -> None:
    path = tmp_path / "empty.yaml"
    path.write_text(text)
    data, locs = load_yaml_file(path)
    assert data is None
    assert locs.lookup(()) is None
    assert locs.where(("a",)) == (str(path), None, None)


def test_load_file(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + SCENARIO.encode())  # a UTF-8 BOM is accepted
    data, locs = load_yaml_file(path)
    assert isinstance(data, dict) and data["tracking"] == {"method": "ndeat", "k_sigma": 0.5}
    assert locs.file == str(path)
    assert locs.where(("tracking", "k_sigma")) == (str(path), 4, 12)


def test_format_key() -> None:
    assert format_key(("path", "waypoints", 2, 0)) == "path.waypoints[2][0]"
    assert format_key(("tracking", "k_sigma")) == "tracking.k_sigma"
    assert format_key(()) == ""


@pytest.mark.parametrize(
    ("item", "path", "value"),
    [("tracking.method=ndeat", ("tracking", "method"), "ndeat"),
     ("initial.error.x=-1.5", ("initial", "error", "x"), -1.5),
     ("tracking.k_sigma=1e-3", ("tracking", "k_sigma"), 1e-3),
     ("perturbations.saturation={T_d: [0, 20]}", ("perturbations", "saturation"),
      {"T_d": [0, 20]}),
     ("flag=yes", ("flag",), "yes"),
     ("flag=false", ("flag",), False),
     ("n=10", ("n",), 10),
     ("eq=a=b", ("eq",), "a=b"),
     ("empty=", ("empty",), None),
     ("_x.y_2=[1, 2]", ("_x", "y_2"), [1, 2])],
)
def test_parse_override(item: str, path: tuple[str, ...], value: object) -> None:
    assert parse_override(item) == (path, value, item)


@pytest.mark.parametrize(
    ("item", "message"),
    [("tracking.method", "expected KEY=VALUE, got 'tracking.method'"),
     ("=3", "invalid key '' in '=3'"),
     ("a..b=1", "invalid key 'a..b'"),
     ("1a=2", "invalid key '1a'"),
     ("a-b=2", "invalid key 'a-b'"),
     ("a =1", "invalid key 'a '"),
     ("a.b=[1,", "YAML syntax error"),
     ("a=!!python/object:os.system x", "tag '!!python/object:os.system' is not allowed"),
     ("a={b: 1, b: 2}", "duplicate key 'b'")],
)
def test_parse_override_errors(item: str, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_override(item)
    assert info.value.file == "<--set>"
    assert message in str(info.value)
    assert repr(item) in str(info.value)


def _loaded() -> tuple[dict[str, object], Locations]:
    data, locs = load_yaml_text(SCENARIO, "s.yaml")
    assert isinstance(data, dict)
    return data, locs


def test_apply_overrides_sets_values_on_a_copy() -> None:
    data, locs = _loaded()
    items = ["tracking.k_sigma=2", "initial.error.x=-1.5", "tracking.k_sigma=3"]
    result = apply_overrides(data, locs, [parse_override(i) for i in items])
    assert result["tracking"] == {"method": "ndeat", "k_sigma": 3}
    assert result["initial"] == {"error": {"x": -1.5}}
    assert data["tracking"] == {"method": "ndeat", "k_sigma": 0.5}
    assert "initial" not in data
    assert apply_overrides(data, locs, ["tracking.method=tt"])["tracking"] == {
        "method": "tt", "k_sigma": 0.5}


def test_override_positions_report_set() -> None:
    data, locs = _loaded()
    apply_overrides(data, locs, ["tracking.k_sigma=-1", "initial.error.x=-1.5",
                                 "path.waypoints=[]"])
    assert locs.where(("tracking", "k_sigma")) == ("<--set>", None, None)
    assert locs.lookup(("tracking", "k_sigma")) is None
    assert locs.override_item(("tracking", "k_sigma")) == "tracking.k_sigma=-1"
    err = locs.error(("tracking", "k_sigma"), "must be > 0")
    assert str(err) == "<--set>: tracking.k_sigma: must be > 0 (from --set 'tracking.k_sigma=-1')"
    # siblings and parents keep their file positions
    assert locs.where(("tracking", "method")) == ("s.yaml", 3, 11)
    assert locs.where(("tracking", "a_rt")) == ("s.yaml", 3, 3)
    assert locs.override_item(("tracking", "method")) is None
    # intermediate mappings created by an override come from it too
    assert locs.where(("initial", "error", "y")) == ("<--set>", None, None)
    assert locs.override_item(("initial",)) == "initial.error.x=-1.5"
    # a replaced subtree forgets its old file positions
    assert locs.where(("path", "waypoints", 0, 1)) == ("<--set>", None, None)
    assert locs.where(("path", "name")) == ("s.yaml", 11, 9)


def test_later_override_of_a_parent_wins() -> None:
    data, locs = _loaded()
    result = apply_overrides(data, locs, ["tracking.k_sigma=1", "tracking={method: tt}"])
    assert result["tracking"] == {"method": "tt"}
    assert locs.override_item(("tracking", "k_sigma")) == "tracking={method: tt}"


def test_override_through_a_non_mapping_fails() -> None:
    data, locs = _loaded()
    with pytest.raises(ScenarioError) as info:
        apply_overrides(data, locs, ["path.waypoints.x=1"])
    err = info.value
    assert err.file == "<--set>" and err.key == "path.waypoints.x"
    assert "cannot apply 'path.waypoints.x=1': path.waypoints is not a mapping (found list)" in (
        str(err))
