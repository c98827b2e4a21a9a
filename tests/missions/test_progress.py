"""The progress bar: rate and time left on a terminal, nothing elsewhere."""

import io

from missions.progress import StepProgress


def test_off_a_terminal_the_bar_writes_nothing(capsys):
    bar = StepProgress("quickstart")
    for step in range(11):
        bar(step, 10)
    bar.close()
    assert capsys.readouterr().err == ""


def test_on_a_terminal_it_shows_steps_rate_and_time_left(monkeypatch):
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    err = Tty()
    monkeypatch.setattr("sys.stderr", err)
    bar = StepProgress("quickstart")
    for step in range(11):
        bar(step, 10)
    bar.close()
    out = err.getvalue()
    assert "quickstart" in out and "10/10" in out and "step/s" in out and "<" in out
