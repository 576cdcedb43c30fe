"""StopSignals: the first stop signal only sets a flag, a second one interrupts."""

from __future__ import annotations

import os
import signal

import pytest

from mntf_common.spinning import StopSignals


def test_first_signal_sets_the_flag_second_interrupts() -> None:
    old = signal.getsignal(signal.SIGUSR1)
    try:
        stop = StopSignals().install([signal.SIGUSR1])
        assert stop.requested is None
        os.kill(os.getpid(), signal.SIGUSR1)  # Python runs the handler right after os.kill
        assert stop.requested == "SIGUSR1"
        with pytest.raises(KeyboardInterrupt, match="second stop signal SIGUSR1"):
            os.kill(os.getpid(), signal.SIGUSR1)
    finally:
        signal.signal(signal.SIGUSR1, old)
