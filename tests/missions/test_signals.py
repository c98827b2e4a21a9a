"""One way to stop a run: Ctrl-C and SIGTERM are requests honoured at a safe point."""

import os
import signal
import threading

import pytest

from missions.signals import StopSignals, shielded


def deliver(signum: int) -> None:
    """Send ourselves a signal and let Python run its handler."""
    os.kill(os.getpid(), signum)
    signal.sigtimedwait([], 0.2)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_the_first_signal_is_recorded_and_raised_at_the_next_check(signum):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with StopSignals().installed() as stop:
        deliver(signum)  # nothing raised here, in the middle of whatever ran
        assert stop.requested and stop.signum == signum and stop.wait(0)
        with pytest.raises(KeyboardInterrupt):
            stop.check()
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_second_signal_stops_at_once():
    with StopSignals().installed() as stop:
        deliver(signal.SIGTERM)
        with pytest.raises(KeyboardInterrupt):
            deliver(signal.SIGINT)
        assert stop.signum == signal.SIGTERM


def test_on_stop_callbacks_run_when_a_stop_is_requested_and_only_within_their_block():
    calls = []
    stop = StopSignals()
    with stop.installed():
        with stop.on_stop(lambda: calls.append("cancel the mission")):
            assert calls == []
            deliver(signal.SIGINT)
            assert calls == ["cancel the mission"]
        with stop.on_stop(lambda: calls.append("late")):  # already requested: at once
            pass
    assert calls == ["cancel the mission", "late"]
    assert stop.wait(0)


def test_shielded_holds_signals_until_the_block_is_done_then_hands_them_on():
    written = []
    with StopSignals().installed() as stop:
        with shielded():
            deliver(signal.SIGTERM)
            written.append("summary.json")
            assert not stop.requested  # held, not yet handed on
        assert written == ["summary.json"] and stop.requested
    # Without a stop request installed, the default Ctrl-C raises after the block
    # (installed here: a runner started in the background may have SIGINT ignored).
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt), shielded():
            deliver(signal.SIGINT)
            written.append("belief_final.npz")
        assert written == ["summary.json", "belief_final.npz"]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, inherited)


def test_off_the_main_thread_nothing_is_installed():
    errors = []

    def work() -> None:
        try:
            with StopSignals().installed(), shielded():
                pass
        except Exception as exc:  # signal.signal would raise ValueError here
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert errors == []
