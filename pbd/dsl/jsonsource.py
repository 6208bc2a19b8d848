"""A JSON reader that remembers where every value came from.

The standard library's parser forgets positions, yet every diagnostic must
name line:column. This small recursive-descent reader returns the same Python
values as ``json.loads`` plus a map from JSON pointer to (line, column), and
reports syntax errors with their position. Duplicate keys are recorded, since
``json.loads`` silently keeps the last one and a reviewer should hear of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from pbd.dsl.diagnostics import pointer_join

_WHITESPACE = " \t\n\r"
_DIGITS = "0123456789"
_HEX = "0123456789abcdefABCDEF"
_ESCAPES = {'"': '"', "\\": "\\", "/": "/", "b": "\b", "f": "\f", "n": "\n", "r": "\r", "t": "\t"}


class JsonSyntaxError(ValueError):
    """Malformed JSON, located."""

    def __init__(self, message: str, line: int, column: int) -> None:
        super().__init__(f"{message} at line {line} column {column}")
        self.message = message
        self.line = line
        self.column = column


@dataclass
class SourceMap:
    """Positions of the values of one parsed document, by JSON pointer."""

    positions: dict[str, tuple[int, int]] = field(default_factory=dict)
    key_positions: dict[str, tuple[int, int]] = field(default_factory=dict)
    duplicate_keys: list[str] = field(default_factory=list)

    def locate(self, pointer: str) -> tuple[int, int]:
        """Line and column of ``pointer``, or of its nearest existing ancestor."""
        probe = pointer
        while True:
            if probe in self.key_positions:
                return self.key_positions[probe]
            if probe in self.positions:
                return self.positions[probe]
            if not probe:
                return (1, 1)
            probe = probe.rsplit("/", 1)[0]


class _Reader:
    def __init__(self, text: str) -> None:
        self.text = text
        self.pos = 0
        self.line = 1
        self.line_start = 0
        self.map = SourceMap()

    # -- position bookkeeping -------------------------------------------------
    def here(self) -> tuple[int, int]:
        return self.line, self.pos - self.line_start + 1

    def error(self, message: str) -> JsonSyntaxError:
        line, column = self.here()
        return JsonSyntaxError(message, line, column)

    def skip_whitespace(self) -> None:
        text, n = self.text, len(self.text)
        while self.pos < n and text[self.pos] in _WHITESPACE:
            if text[self.pos] == "\n":
                self.line += 1
                self.line_start = self.pos + 1
            self.pos += 1

    def peek(self) -> str:
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def found(self) -> str:
        c = self.peek()
        return "end of file" if not c else repr(c)

    # -- grammar --------------------------------------------------------------
    def document(self) -> Any:
        self.skip_whitespace()
        if not self.peek():
            raise self.error("empty document: expected a JSON value")
        value = self.value("")
        self.skip_whitespace()
        if self.peek():
            raise self.error(
                f"expected end of file after the top-level value, found {self.found()}"
            )
        return value

    def value(self, pointer: str) -> Any:
        self.map.positions[pointer] = self.here()
        c = self.peek()
        if c == "{":
            return self.object(pointer)
        if c == "[":
            return self.array(pointer)
        if c == '"':
            return self.string()
        if c == "-" or (c and c in _DIGITS):
            return self.number()
        for word, val in (("true", True), ("false", False), ("null", None)):
            if self.text.startswith(word, self.pos):
                self.pos += len(word)
                return val
        if not c:
            raise self.error("unexpected end of file: the JSON is truncated")
        raise self.error(f"expected a JSON value, found {self.found()}")

    def object(self, pointer: str) -> dict[str, Any]:
        self.pos += 1
        result: dict[str, Any] = {}
        self.skip_whitespace()
        if self.peek() == "}":
            self.pos += 1
            return result
        while True:
            self.skip_whitespace()
            if self.peek() != '"':
                if not self.peek():
                    raise self.error(
                        "unexpected end of file inside an object: the JSON is truncated"
                    )
                raise self.error(f"expected a string key, found {self.found()}")
            key_at = self.here()
            key = self.string()
            child = pointer_join(pointer, key)
            if key in result:
                self.map.duplicate_keys.append(child)
            self.map.key_positions[child] = key_at
            self.skip_whitespace()
            if self.peek() != ":":
                raise self.error(f"expected ':' after key {key!r}, found {self.found()}")
            self.pos += 1
            self.skip_whitespace()
            result[key] = self.value(child)
            self.skip_whitespace()
            c = self.peek()
            if c == ",":
                self.comma("}")
                continue
            if c == "}":
                self.pos += 1
                return result
            if not c:
                raise self.error("unexpected end of file inside an object: the JSON is truncated")
            raise self.error(f"expected ',' or '}}' in an object, found {self.found()}")

    def comma(self, closing: str) -> None:
        """Step over a ',' between two members; a ',' right before ``closing`` is a
        trailing comma, reported where it stands (not at the bracket after it)."""
        at = self.here()
        self.pos += 1
        self.skip_whitespace()
        if self.peek() == closing:
            raise JsonSyntaxError(
                f"trailing comma before {closing!r}: JSON allows none (remove it)", *at
            )

    def array(self, pointer: str) -> list[Any]:
        self.pos += 1
        result: list[Any] = []
        self.skip_whitespace()
        if self.peek() == "]":
            self.pos += 1
            return result
        while True:
            self.skip_whitespace()
            result.append(self.value(pointer_join(pointer, len(result))))
            self.skip_whitespace()
            c = self.peek()
            if c == ",":
                self.comma("]")
                continue
            if c == "]":
                self.pos += 1
                return result
            if not c:
                raise self.error("unexpected end of file inside an array: the JSON is truncated")
            raise self.error(f"expected ',' or ']' in an array, found {self.found()}")

    def string(self) -> str:
        self.pos += 1
        parts: list[str] = []
        text, n = self.text, len(self.text)
        start = self.pos
        while True:
            if self.pos >= n:
                raise self.error("unterminated string: the JSON is truncated")
            c = text[self.pos]
            if c == '"':
                parts.append(text[start : self.pos])
                self.pos += 1
                return "".join(parts)
            if c == "\\":
                parts.append(text[start : self.pos])
                esc = text[self.pos + 1 : self.pos + 2]
                if esc in _ESCAPES:
                    parts.append(_ESCAPES[esc])
                    self.pos += 2
                elif esc == "u":
                    parts.append(self.unicode_escape())
                else:
                    raise self.error(f"invalid escape \\{esc} in a string")
                start = self.pos
                continue
            if c == "\n" or ord(c) < 0x20:
                raise self.error("control character in a string (missing closing quote?)")
            self.pos += 1

    def unicode_escape(self) -> str:
        """``\\uXXXX`` at ``pos``, joining a UTF-16 surrogate pair as ``json.loads`` does."""
        code = self.hex4(self.pos + 2)
        self.pos += 6
        if 0xD800 <= code < 0xDC00 and self.text.startswith("\\u", self.pos):
            low = self.hex4(self.pos + 2)
            if 0xDC00 <= low < 0xE000:
                self.pos += 6
                return chr(0x10000 + ((code - 0xD800) << 10) + (low - 0xDC00))
        return chr(code)

    def hex4(self, start: int) -> int:
        digits = self.text[start : start + 4]
        if len(digits) != 4 or any(c not in _HEX for c in digits):
            raise self.error(f"invalid unicode escape \\u{digits}")
        return int(digits, 16)

    def number(self) -> int | float:
        text, start = self.text, self.pos
        n = len(text)
        if self.peek() == "-":
            self.pos += 1
        digits_start = self.pos
        while self.pos < n and text[self.pos] in _DIGITS:
            self.pos += 1
        if self.pos == digits_start:
            raise self.error("expected digits in a number")
        if text[digits_start] == "0" and self.pos - digits_start > 1:
            self.pos = digits_start
            raise self.error("leading zeros are not allowed in a number")
        is_float = False
        if self.pos < n and text[self.pos] == ".":
            is_float = True
            self.pos += 1
            frac_start = self.pos
            while self.pos < n and text[self.pos] in _DIGITS:
                self.pos += 1
            if self.pos == frac_start:
                raise self.error("expected digits after the decimal point")
        if self.pos < n and text[self.pos] in "eE":
            is_float = True
            self.pos += 1
            if self.pos < n and text[self.pos] in "+-":
                self.pos += 1
            exp_start = self.pos
            while self.pos < n and text[self.pos] in _DIGITS:
                self.pos += 1
            if self.pos == exp_start:
                raise self.error("expected digits in the exponent")
        literal = text[start : self.pos]
        if not is_float:
            try:
                return int(literal)
            except ValueError:  # beyond Python's integer string conversion limit
                self.pos = start
                raise self.error(f"integer of {len(literal)} digits is too long") from None
        value = float(literal)
        if math.isinf(value):
            self.pos = start
            raise self.error(f"number {literal[:40]} is out of range")
        return value


def parse_json(text: str) -> tuple[Any, SourceMap]:
    """Parse ``text``; return the value and its source map, or raise JsonSyntaxError."""
    reader = _Reader(text)
    try:
        value = reader.document()
    except RecursionError:
        raise reader.error("the JSON is nested too deeply") from None
    return value, reader.map
