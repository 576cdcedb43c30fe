"""StatusLine: a redrawn line on a terminal, plain periodic lines in a file."""

from __future__ import annotations

import io

from mntf_bringup.commands.progress import StatusLine


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_file_gets_plain_lines_every_period() -> None:
    out, t = io.StringIO(), [0.0]
    line = StatusLine(out, period=10.0, clock=lambda: t[0])
    for i in range(30):  # one status per second for 30 s
        line.show(f"status {i}")
        t[0] += 1.0
    assert "\r" not in out.getvalue()
    assert out.getvalue().splitlines() == ["status 0", "status 10", "status 20"]
    with line.phase("training", 60.0) as update:
        for s in range(0, 61, 5):
            t[0] += 5.0
            update(float(s))
    text = out.getvalue().splitlines()[3:]
    assert text[0] == "training: starting (60 s)" and text[-1] == "training: done"
    assert all("\r" not in x for x in text) and 3 <= len(text) <= 10


def test_a_terminal_gets_one_redrawn_line_and_a_bar() -> None:
    out = Terminal()
    line = StatusLine(out)
    line.show("a")
    line.show("b")
    assert out.getvalue().count("\r") == 2 and "\n" not in out.getvalue()
    with line.phase("training", 10.0) as update:
        update(10.0)
    assert "training" in out.getvalue() and "10/10 s" in out.getvalue()


def test_quiet_writes_nothing() -> None:
    out = io.StringIO()
    line = StatusLine(out, quiet=True)
    line.show("x", force=True)
    with line.phase("p", 5.0) as update:
        update(5.0)
    assert out.getvalue() == ""
