"""docs/results.md tables every status code of every solver (softshape._status), as defined."""

from __future__ import annotations

import re
from enum import IntEnum
from pathlib import Path

from softshape import _status

DOC = Path(__file__).resolve().parents[1] / "docs" / "results.md"


def _enums() -> list[type[IntEnum]]:
    return [
        v
        for v in vars(_status).values()
        if isinstance(v, type) and issubclass(v, IntEnum) and v is not IntEnum
    ]


def test_every_status_code_is_in_the_table_with_its_number():
    text = DOC.read_text()
    enums = _enums()
    assert len(enums) >= 7
    for enum in enums:
        head = re.search(rf"^## `{enum.__name__}`.*?(?=^## |\Z)", text, flags=re.M | re.S)
        assert head, f"{enum.__name__} has no section in {DOC.name}"
        rows = dict(re.findall(r"^\| (\d+) \| `(\w+)` \|", head.group(0), flags=re.M))
        assert rows == {str(int(m)): m.name for m in enum}, enum.__name__
        assert enum(0).name == next(iter(enum)).name  # 0 is the success code, listed first
