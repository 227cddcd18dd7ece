"""runio.StatusLine, the progress line of long work (the specimen build): on a terminal one line
redrawn in place with '\\r' (at most every `every` s, at once on a stage change, with an ETA for
the stage when a fraction is given, cut to the terminal's width); elsewhere a plain line per
stage change and then at most every `plain_every` s. A fake stream and a fake clock."""
import io

import pytest

from rockfill.common import progress


class Stream(io.StringIO):
    def __init__(self, tty):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def line(tty, **kw):
    s, c = Stream(tty), Clock()
    return progress.StatusLine("specimen", stream=s, clock=c, **kw), s, c


@pytest.fixture(autouse=True)
def wide_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")  # shutil.get_terminal_size reads it first


def test_tty_one_line_redrawn_in_place_with_an_eta():
    st, s, c = line(True, every=0.5)
    st("compacting", 0.0, "start")
    c.t += 10.0
    st("compacting", 0.25, "z 3.1")  # 10 s for a quarter: 30 s to go
    out = s.getvalue()
    assert "\n" not in out and out.count("\r") == 2 and out.startswith("\r")
    last = out.split("\r")[-1]
    assert last.startswith("specimen: compacting  25%, ETA 30 s: z 3.1")
    c.t += 30.0
    st("compacting", 0.8, "z 4.4")  # 40 s for 0.8: 10 s to go
    assert out != s.getvalue() and s.getvalue().split("\r")[-1].startswith("specimen: compacting  80%, ETA 10 s: z 4.4")
    st.close()
    assert s.getvalue().endswith("\n") and s.getvalue().count("\n") == 1


def test_tty_eta_per_stage_and_none_without_a_fraction():
    st, s, c = line(True)
    st("growing exo-disks", 0.5, "a")
    assert "ETA" not in s.getvalue()  # the stage just started: no rate yet (not 'ETA 0 s')
    c.t += 20.0
    st("compacting", None, "b")  # a new stage: drawn at once, no fraction, no ETA
    assert s.getvalue().split("\r")[-1].rstrip() == "specimen: compacting: b"
    c.t += 4.0
    st("compacting", 0.5, "c")  # the stage started 4 s ago (not 24): ETA 4 s
    assert "ETA 4 s" in s.getvalue().split("\r")[-1]
    c.t += 1.0
    st("compacting", 1.0, "d")  # done: no ETA
    assert "ETA" not in s.getvalue().split("\r")[-1] and "100%" in s.getvalue().split("\r")[-1]


def test_tty_redraws_at_most_every_interval_and_pads_a_shorter_line():
    st, s, c = line(True, every=0.5)
    st("compacting", None, "a long note about the walls")
    n = s.getvalue().count("\r")
    for _ in range(4):
        c.t += 0.1
        st("compacting", None, "x")
    assert s.getvalue().count("\r") == n  # 0.4 s: not redrawn
    c.t += 0.2
    st("compacting", None, "short")
    parts = s.getvalue().split("\r")
    assert len(parts) == n + 2 and parts[-1].rstrip() == "specimen: compacting: short"
    assert len(parts[-1]) == len(parts[-2])  # blanks over the rest of the longer line


def test_tty_line_cut_to_the_terminal_width(monkeypatch):
    monkeypatch.setenv("COLUMNS", "40")
    st, s, _ = line(True)
    st("compacting", 0.5, "x" * 100)
    drawn = s.getvalue().split("\r")[-1]
    assert len(drawn) <= 39 and drawn.startswith("specimen: compacting  50%")


def test_plain_lines_on_stage_change_and_every_interval():
    st, s, c = line(False, every=0.5, plain_every=30.0)
    st("growing exo-disks", 0.1, "a")
    for _ in range(10):  # 20 s of calls in the same stage: nothing more
        c.t += 2.0
        st("growing exo-disks", 0.2, "b")
    assert s.getvalue().splitlines() == ["specimen: growing exo-disks  10%: a"]
    c.t += 10.0  # 30 s since the last line
    st("growing exo-disks", 0.6, "c")
    c.t += 1.0
    st("compacting", None, "d")  # a new stage: at once
    c.t += 1.0
    st("compacting", None, "e")
    lines = s.getvalue().splitlines()
    assert len(lines) == 3 and "\r" not in s.getvalue()
    assert lines[1].startswith("specimen: growing exo-disks  60%, ETA 20 s: c")  # 30 s for 0.6
    assert lines[2] == "specimen: compacting: d"
    st.close()
    assert s.getvalue().count("\n") == 3  # nothing to end on a plain stream


def test_close_without_output_writes_nothing():
    st, s, _ = line(True)
    st.close()
    assert s.getvalue() == ""
