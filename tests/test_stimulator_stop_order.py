"""Ctrl-C while an answer is awaited: the stop is the last packet written, and the answer still on its way is read
(and logged) before the stop's, without being taken for it.

The player waits for every answer, so when Ctrl-C comes while an update's answer is on its way, that answer reaches
the host after the stop was written.  A scripted P24 link here forces that order on every run, which the
pseudo-terminal test of ``fesgait stimulate`` (tests/test_stimulator_player.py) meets only when the signal happens
to come before the answer is read.
"""

from __future__ import annotations

import signal
import threading

import numpy as np
import pytest

from fesgait.device import sciencemode4
from fesgait.device.build import SessionOptions, build_session
from fesgait.device.commands import DevicePacket
from fesgait.device.player import CadenceTrigger, Player, VirtualClock
from fesgait.device.session import Curve, Session
from fesgait.model.params import CHANNELS

#: Three frames of 40 ms: two that stimulate, then all off.
LEVELS = np.array([[0.5, 0.0, 0.0, 1.0], [0.5, 0.8, 0.3, 0.0], [0.0, 0.0, 0.0, 0.0]])


def p24_session() -> Session:
    curves = {c: Curve(60.0, 300.0, i, True) for c, i in zip(CHANNELS, (20.0, 40.0, 60.0, 80.0), strict=True)}
    opts = SessionOptions("p24", 25.0, 40.0, 0.0, 0.0, {c: k + 1 for k, c in enumerate(CHANNELS)}, {})
    return build_session(LEVELS, 120.0, 60.0, 0.05, curves, opts)


class InterruptedP24:
    """A P24 that answers every packet at once (result 0), and a Ctrl-C that comes while the answer to the
    ``interrupt_at``-th update is awaited, before it is read: that answer stays on the line.

    Every read returns one packet, as a port returns an answer that came alone.  ``written`` holds every packet
    the host wrote, as the device read it.
    """

    def __init__(self, clock: VirtualClock, interrupt_at: int):
        self.clock, self.interrupt_at = clock, interrupt_at
        self.written: list[DevicePacket] = []
        self.line = b""
        self.updates = 0
        self.interrupted = False

    def write(self, data: bytes) -> None:
        packets, rest = sciencemode4.split_packets(data)
        assert len(packets) == 1 and rest == b""
        p = packets[0]
        self.written.append(p)
        self.updates += p.command == sciencemode4.ML_UPDATE
        answer = bytes([0, 4, 0x0F, 0, 0, 0, 0]) if p.command == sciencemode4.ML_GET_CURRENT_DATA else bytes([0])
        self.line += sciencemode4.frame(p.number, p.command + 1, answer)

    def read(self, timeout_s: float) -> bytes:
        if self.updates == self.interrupt_at and not self.interrupted:
            self.interrupted = True
            raise KeyboardInterrupt  # where the player waits: the signal handler raises inside the port's read
        if not self.line:
            self.clock.sleep_until(self.clock.now() + timeout_s)
            return b""
        end = ((self.line[2] ^ sciencemode4.KEY) << 8) | (self.line[4] ^ sciencemode4.KEY)  # one packet a read
        data, self.line = self.line[:end], self.line[end:]
        return data


@pytest.mark.parametrize("interrupt_at", [1, 2, 3])
def test_ctrl_c_while_an_update_is_answered_leaves_the_stop_last(interrupt_at: int) -> None:
    clock = VirtualClock()
    link = InterruptedP24(clock, interrupt_at)
    player = Player(p24_session(), link, clock, CadenceTrigger(clock, 0.12, 0), 30.0, 5.0, response_s=0.1)
    outcome = player.play()

    assert link.interrupted
    assert outcome.reason == "interrupted (Ctrl-C)" and outcome.fault and outcome.stop_acknowledged is True
    commands = [p.command for p in link.written]
    assert commands == [sciencemode4.ML_INIT] + [sciencemode4.ML_UPDATE] * interrupt_at + [sciencemode4.ML_STOP]
    update, stop = link.written[-2:]
    # the log: the stop sent, then the interrupted update's answer, then the stop's answer, and nothing after it
    assert [(e.direction, e.what) for e in outcome.log[-3:]] == [
        ("sent", "stop"),
        ("received", f"command {sciencemode4.ML_UPDATE_ACK} number {update.number} data 00"),
        ("received", f"command {sciencemode4.ML_STOP_ACK} number {stop.number} data 00"),
    ]
    assert [e.direction for e in outcome.log].count("sent") == len(link.written)


class SignalledP24(InterruptedP24):
    """A P24 whose port takes a real SIGINT while the ``interrupt_at``-th update is being written: the signal
    comes after the device got the packet and before the write returns."""

    def write(self, data: bytes) -> None:
        super().write(data)
        if self.updates == self.interrupt_at and not self.interrupted:
            self.interrupted = True
            signal.pthread_kill(threading.main_thread().ident or 0, signal.SIGINT)

    def read(self, timeout_s: float) -> bytes:
        if not self.line:
            self.clock.sleep_until(self.clock.now() + timeout_s)
            return b""
        end = ((self.line[2] ^ sciencemode4.KEY) << 8) | (self.line[4] ^ sciencemode4.KEY)
        data, self.line = self.line[:end], self.line[end:]
        return data


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="needs POSIX signals")
def test_a_packet_written_as_ctrl_c_comes_is_in_the_log() -> None:
    """Without holding the signal over the write and its log entry, the KeyboardInterrupt comes out of the write
    and the update the device got is missing from the log."""
    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, interrupt)
    try:
        clock = VirtualClock()
        link = SignalledP24(clock, 2)
        player = Player(p24_session(), link, clock, CadenceTrigger(clock, 0.12, 0), 30.0, 5.0, response_s=0.1)
        outcome = player.play()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert link.interrupted
    assert outcome.reason == "interrupted (Ctrl-C)" and outcome.stop_acknowledged is True
    sent = [e for e in outcome.log if e.direction == "sent"]
    assert len(sent) == len(link.written)
    assert [p.command for p in link.written][-3:] == [sciencemode4.ML_UPDATE, sciencemode4.ML_UPDATE,
                                                      sciencemode4.ML_STOP]
