"""The located JSON reader: positions by pointer, located syntax errors, json.loads parity."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pbd.dsl.jsonsource import JsonSyntaxError, parse_json

from .helpers import EXAMPLES, position_of

DOC = """{
  "name": "t",
  "steps": [
    {"type": "Wait", "duration": 1.5},
    {"type": "Confirm",
     "message": "go?"}
  ],
  "a/b": {"~k": [true, null]}
}
"""


def test_value_positions_by_pointer():
    value, source = parse_json(DOC)
    assert value == json.loads(DOC)
    assert source.positions[""] == (1, 1)
    assert source.positions["/name"] == position_of(DOC, '"t"')
    assert source.positions["/steps"] == position_of(DOC, "[")
    assert source.positions["/steps/0"] == position_of(DOC, '{"type": "Wait"')
    assert source.positions["/steps/0/duration"] == position_of(DOC, "1.5")
    assert source.positions["/steps/1/message"] == position_of(DOC, '"go?"')


def test_key_positions_by_pointer():
    _, source = parse_json(DOC)
    assert source.key_positions["/name"] == position_of(DOC, '"name"')
    assert source.key_positions["/steps/1/message"] == (6, 6)
    assert source.key_positions["/a~1b"] == position_of(DOC, '"a/b"')
    assert source.key_positions["/a~1b/~0k"] == position_of(DOC, '"~k"')
    assert source.positions["/a~1b/~0k/1"] == position_of(DOC, "null")


def test_locate_prefers_the_key_and_falls_back_to_the_nearest_ancestor():
    _, source = parse_json(DOC)
    assert source.locate("/steps/0/duration") == position_of(DOC, '"duration"')
    assert source.locate("/steps/0/missing") == position_of(DOC, '{"type": "Wait"')
    assert source.locate("/steps/7/x") == position_of(DOC, '"steps"')
    assert source.locate("/nothing/at/all") == (1, 1)
    assert source.locate("") == (1, 1)


def test_duplicate_keys_are_recorded_and_the_last_wins():
    text = '{"a": 1, "b": {"c": 1, "c": 2}, "a": 3}'
    value, source = parse_json(text)
    assert value == json.loads(text) == {"a": 3, "b": {"c": 2}}
    assert source.duplicate_keys == ["/b/c", "/a"]


def _error(text: str, *, reference: bool = True) -> JsonSyntaxError:
    with pytest.raises(JsonSyntaxError) as info:
        parse_json(text)
    if reference:
        with pytest.raises(json.JSONDecodeError):
            json.loads(text)  # the reference parser agrees that the text is malformed
    return info.value


@pytest.mark.parametrize(
    ("text", "line", "column", "words"),
    [
        ('{\n  "a": [1, 2', 2, 13, "truncated"),
        ('{\n  "a": {"b": 1', 2, 15, "truncated"),
        ('{\n  "a": ', 2, 8, "truncated"),
        ('{\n  "a": "abc', 2, 12, "unterminated string"),
        ('{"a": 1,}', 1, 8, "trailing comma before '}'"),
        ("[1, 2,]", 1, 6, "trailing comma before ']'"),
        ('{"a": "x\\qy"}', 1, 9, "invalid escape"),
        ('{"a": "\\u12g4"}', 1, 8, "invalid unicode escape"),
        ('{"a": "line\nbreak"}', 1, 12, "control character"),
        ('{"a" 1}', 1, 6, "expected ':'"),
        ('{"a": 1 "b": 2}', 1, 9, "expected ',' or '}'"),
        ("[1 2]", 1, 4, "expected ',' or ']'"),
        ("{'a': 1}", 1, 2, "expected a string key"),
        ('{"a": tru}', 1, 7, "expected a JSON value"),
        ('{"a": 01}', 1, 7, "leading zeros"),
        ('{"a": 1.}', 1, 9, "decimal point"),
        ('{"a": 1e}', 1, 9, "exponent"),
        ('{"a": -}', 1, 8, "digits"),
        ('{"a": 1} x', 1, 10, "end of file"),
        ("", 1, 1, "empty document"),
        ("  \n ", 2, 2, "empty document"),
        ('{"a": ²}', 1, 7, "expected a JSON value"),
    ],
)
def test_syntax_errors_are_located(text, line, column, words):
    err = _error(text)
    assert (err.line, err.column) == (line, column)
    assert words in err.message


@pytest.mark.parametrize("word", ["NaN", "Infinity", "-Infinity"])
def test_non_json_numbers_are_rejected(word):
    """``json.loads`` accepts these as an extension; JSON (and the schema) does not."""
    with pytest.raises(JsonSyntaxError):
        parse_json(f'{{"a": {word}}}')


def test_a_truncated_example_is_located_at_its_end():
    text = (EXAMPLES / "wafer_tray_stacking.json").read_text()
    cut = text[: len(text) // 2]
    err = _error(cut)
    assert "truncated" in err.message
    assert (err.line, err.column) == position_of(cut + "\0", "\0")


def test_very_deep_nesting_is_a_located_error_not_a_crash():
    err = _error("[" * 5000, reference=False)  # json.loads itself hits RecursionError
    assert "nested too deeply" in err.message
    assert err.line == 1


def test_unicode_escapes_match_json_loads():
    for text in ['"\\u00e9"', '"\\ud83d\\ude00"', '"\\ud83d"', '"\\ude00\\ud83d"', '"a\\/b"']:
        assert parse_json(text)[0] == json.loads(text)


def test_numbers_match_json_loads():
    for text in ["0", "-0", "12", "-3.25", "1e3", "1E-3", "2.5e+2", "-0.0", str(2**70)]:
        value = parse_json(text)[0]
        assert value == json.loads(text)
        assert type(value) is type(json.loads(text))


def test_examples_parse_as_json_loads_does():
    for path in sorted(EXAMPLES.rglob("*.json")):
        text = path.read_text()
        assert parse_json(text)[0] == json.loads(text), path


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4)
    ),
    max_leaves=25,
)


@settings(max_examples=200, deadline=None)
@given(json_values, st.booleans(), st.sampled_from([None, 0, 2]))
def test_round_trip_equals_json_loads(value, ascii_only, indent):
    text = json.dumps(value, ensure_ascii=ascii_only, indent=indent)
    parsed, source = parse_json(text)
    assert parsed == json.loads(text)
    assert source.positions[""] == position_of(text, text.lstrip()[0])
    for line, column in source.positions.values():
        assert 1 <= line <= text.count("\n") + 1
        assert column >= 1


def test_an_integer_too_long_to_convert_is_a_located_error():
    err = _error('{"a": ' + "9" * 5000 + "}", reference=False)  # json.loads: ValueError
    assert "too long" in err.message
    assert (err.line, err.column) == (1, 7)


def test_a_number_out_of_float_range_is_a_located_error():
    err = _error('{"a": 1e999}', reference=False)  # json.loads gives inf
    assert "out of range" in err.message
    assert (err.line, err.column) == (1, 7)


@pytest.mark.parametrize(
    ("text", "closing", "at"),
    [
        ('{"steps": [\n    {"type": "Wait"},\n  ]\n}', "]", (2, 21)),
        ('{"a": 1,\n}', "}", (1, 8)),
        ("[1, 2,   ]", "]", (1, 6)),
    ],
)
def test_a_trailing_comma_is_named_where_it_stands(text: str, closing: str, at) -> None:
    with pytest.raises(JsonSyntaxError) as raised:
        parse_json(text)
    error = raised.value
    assert (error.line, error.column) == at
    assert f"trailing comma before {closing!r}" in str(error)
    with pytest.raises(json.JSONDecodeError):
        json.loads(text)  # the standard reader refuses it too
