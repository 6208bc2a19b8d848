"""In-place edits of one member of a JSON file: every other byte stays."""

from __future__ import annotations

import json

import pytest

from pbd.dsl.edit import set_member

TEXT = """{
    "name": "cell",
    "camera": {
        "fx": 600.0,
        "mount": {"frame": "tool"},
        "device": null
    }
}
"""


def test_an_existing_member_is_replaced_and_the_rest_kept() -> None:
    out = set_member(TEXT, "/camera", "mount", {"frame": "tool", "x": [1, 2]}, after="mount")
    assert json.loads(out)["camera"]["mount"] == {"frame": "tool", "x": [1, 2]}
    head, tail = TEXT.split('{"frame": "tool"}')
    assert out.startswith(head) and out.endswith(tail)
    assert '\n            "frame": "tool",\n' in out  # indented like its neighbours (4 spaces)


def test_a_new_member_goes_after_its_sibling() -> None:
    out = set_member(TEXT, "/camera", "calibration", {"pairs": 3}, after="mount")
    data = json.loads(out)
    assert list(data["camera"]) == ["fx", "mount", "calibration", "device"]
    assert out.startswith(TEXT[: TEXT.index('"device"')].rstrip(" "))  # nothing before changed
    one_line = set_member('{"camera": {"mount": 1, "fx": 2}}', "/camera", "c", [1], after="mount")
    assert one_line == '{"camera": {"mount": 1, "c": [1], "fx": 2}}'


def test_a_missing_anchor_is_a_key_error() -> None:
    with pytest.raises(KeyError):
        set_member(TEXT, "/camera", "calibration", 1, after="lens")
