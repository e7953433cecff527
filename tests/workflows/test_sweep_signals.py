"""SignalsHeld: a sweep's SIGINT/SIGTERM are held off Dask's blocking calls, then raised.

A signal that lands inside distributed's ``sync()`` leaves its event loop a
failing callback whose traceback tornado prints (the flaky
``test_a_signal_mid_sweep_keeps_the_committed_cells`` of test_sweep_dask.py);
these check the holding itself, in this process, without Dask.
"""

import os
import signal
import time

import pytest

from rig.workflows.sweep import runner
from rig.workflows.sweep.runner import signals_held


@pytest.fixture(autouse=True)
def python_sigint_handler():
    # Python's own SIGINT handler, whatever an earlier test in this worker left (rig's CLI
    # installs its quiet handlers; SIG_IGN or SIG_DFL would not be held, by design)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def _send(signum=signal.SIGINT):
    os.kill(os.getpid(), signum)
    time.sleep(0.02)                    # the handler runs at the next bytecode boundary


def test_a_signal_is_held_until_delivered_and_handlers_come_back():
    before = signal.getsignal(signal.SIGINT)
    reached = False
    with pytest.raises(KeyboardInterrupt):
        with signals_held() as held:
            _send()
            reached = True              # not raised inside the held region
            held.deliver()
    assert reached and signal.getsignal(signal.SIGINT) is before


def test_a_held_signal_is_raised_on_leaving():
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with signals_held():
            _send()
    assert signal.getsignal(signal.SIGINT) is before


def test_a_second_signal_after_the_insist_time_is_raised_at_once(monkeypatch):
    monkeypatch.setattr(runner, "SIGNAL_INSIST_S", 0.05)
    steps = []
    with pytest.raises(KeyboardInterrupt):
        with signals_held():
            _send()
            _send()                     # within the insist time: still held
            steps.append("quick")
            time.sleep(0.1)
            _send()                     # insisting: raised here
            steps.append("never")
    assert steps == ["quick"]


def test_sigterm_goes_to_its_own_handler():
    class Stop(BaseException):
        pass

    def on_term(signum, frame):
        raise Stop

    old = signal.signal(signal.SIGTERM, on_term)
    try:
        with pytest.raises(Stop):
            with signals_held():
                _send(signal.SIGTERM)
        assert signal.getsignal(signal.SIGTERM) is on_term
    finally:
        signal.signal(signal.SIGTERM, old)
