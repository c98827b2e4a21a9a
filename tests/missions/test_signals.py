"""One way to stop a run: SIGTERM does what Ctrl-C does; final writes finish first."""

import os
import signal
import threading

import pytest

from missions.signals import shielded, sigterm_as_ctrl_c


def test_sigterm_raises_keyboard_interrupt_like_ctrl_c_and_the_old_handler_comes_back():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt), sigterm_as_ctrl_c():
        os.kill(os.getpid(), signal.SIGTERM)
        signal.sigtimedwait([], 0.5)  # let Python run the handler
    assert signal.getsignal(signal.SIGTERM) == before


def test_sigterm_goes_to_whatever_handles_ctrl_c_at_that_moment():
    heard = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: heard.append(signum))
    try:
        with sigterm_as_ctrl_c():
            os.kill(os.getpid(), signal.SIGTERM)
            signal.sigtimedwait([], 0.5)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert heard == [signal.SIGINT]


def test_shielded_defers_an_interrupt_until_the_block_is_done():
    done = []
    with pytest.raises(KeyboardInterrupt), sigterm_as_ctrl_c(), shielded():
        os.kill(os.getpid(), signal.SIGTERM)
        signal.sigtimedwait([], 0.5)
        done.append("wrote summary.json")  # reached: the interrupt waited
    assert done == ["wrote summary.json"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_shielded_without_an_interrupt_raises_nothing():
    with shielded():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_off_the_main_thread_both_do_nothing():
    errors = []

    def work() -> None:
        try:
            with sigterm_as_ctrl_c(), shielded():
                pass
        except Exception as exc:  # signal.signal would raise ValueError here
            errors.append(exc)

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert errors == []
