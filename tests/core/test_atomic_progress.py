"""skyeye_core.atomic (write-temp-then-rename) and skyeye_core.progress (plain lines off a terminal)."""

import io
import json

import pytest

from skyeye_core.atomic import atomic_path, atomic_write_json, atomic_write_text
from skyeye_core.progress import PlainProgress, progress


def test_atomic_write_replaces_whole_file_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "sub" / "a.json"
    atomic_write_json(p, {"x": 1})
    atomic_write_json(p, {"x": 2})
    assert json.loads(p.read_text()) == {"x": 2}
    assert [f.name for f in p.parent.iterdir()] == ["a.json"]


def test_atomic_path_keeps_old_file_when_the_writer_fails(tmp_path):
    p = tmp_path / "m.bin"
    atomic_write_text(p, "old")
    with pytest.raises(RuntimeError), atomic_path(p) as tmp:
        tmp.write_text("half")
        raise RuntimeError("disk full")
    assert p.read_text() == "old"
    assert sorted(f.name for f in tmp_path.iterdir()) == ["m.bin"]


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_plain_progress_prints_a_line_per_interval_and_no_carriage_returns():
    out, clock = io.StringIO(), _Clock()
    bar = PlainProgress(total=10, desc="extract", unit="file", file=out, interval_s=5.0, clock=clock)
    for _ in range(4):
        clock.t += 1.0
        bar.update(1)
    assert out.getvalue() == ""  # 4 s: nothing yet
    clock.t += 1.0
    bar.update(1)  # 5 s: one line
    bar.close()
    lines = out.getvalue().splitlines()
    assert lines == ["extract: 5/10 file (50%), 1.0 file/s", "extract: 5/10 file (50%), 1.0 file/s"]
    assert "\r" not in out.getvalue()


def test_progress_picks_plain_lines_off_a_terminal_and_stays_silent_when_disabled():
    out = io.StringIO()  # not a tty
    bar = progress(total=3, desc="x", file=out)
    assert isinstance(bar, PlainProgress)
    quiet = progress(range(3), desc="x", file=out, enabled=False)
    assert list(quiet) == [0, 1, 2] and quiet.n == 3
    assert out.getvalue() == ""
