"""A stop signal is recorded, raises only inside an interruptible block, and waits out a held block;
a prompt waiting for a line stops on it."""

import os
import signal
import sys
import threading

import pytest

from insactor.hal.stop_signals import StopRequested, StopSignals, stop_held


def test_a_signal_inside_an_interruptible_block_raises_its_name():
    with StopSignals() as stop:
        with pytest.raises(StopRequested, match="SIGTERM"):
            with stop.interruptible():
                os.kill(os.getpid(), signal.SIGTERM)
                for _ in range(1000):
                    pass
    assert stop.received == "SIGTERM"


def test_a_signal_inside_a_held_block_raises_when_the_block_ends():
    reached_the_end_of_the_block = False
    with StopSignals() as stop:
        with pytest.raises(StopRequested, match="SIGINT"):
            with stop.interruptible():
                with stop_held():
                    os.kill(os.getpid(), signal.SIGINT)
                    for _ in range(1000):
                        pass
                    reached_the_end_of_the_block = True
    assert reached_the_end_of_the_block


def test_a_signal_outside_an_interruptible_block_is_only_recorded():
    with StopSignals() as stop:
        os.kill(os.getpid(), signal.SIGHUP)
        for _ in range(1000):
            pass
    assert (stop.requested, stop.received) == (True, "SIGHUP")


def test_leaving_restores_the_previous_handlers():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    with StopSignals():
        pass
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_signal_whose_exception_code_in_the_block_swallowed_raises_when_the_block_ends():
    with StopSignals() as stop:
        with pytest.raises(StopRequested, match="SIGTERM"):
            with stop.interruptible():
                try:
                    os.kill(os.getpid(), signal.SIGTERM)
                    for _ in range(1000):
                        pass
                except StopRequested:
                    pass


@pytest.fixture
def terminal_stdin(monkeypatch):
    """A pty as stdin: (the file to type into)."""
    controller, terminal = os.openpty()
    with open(terminal, "r", closefd=True) as stdin, open(controller, "w", closefd=True) as keyboard:
        monkeypatch.setattr(sys, "stdin", stdin)
        yield keyboard


def test_a_prompt_returns_the_typed_line(terminal_stdin, capsys):
    terminal_stdin.write("arm\n")
    terminal_stdin.flush()
    assert StopSignals().ask("arm? ") == "arm"
    assert capsys.readouterr().out == "arm? "


def test_a_prompt_stops_on_a_request_that_no_exception_carried(terminal_stdin):
    stop = StopSignals()
    threading.Timer(0.2, stop.request, args=("SIGTERM",)).start()
    with pytest.raises(StopRequested, match="SIGTERM"):
        stop.ask("arm? ")
