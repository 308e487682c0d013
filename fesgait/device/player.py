"""The player: streams a checked session to a stimulator, one stride per trigger, and stops it on every fault.

Order of a session: (ScienceMode2 only: wait for the device's Init, answer InitAck), init, then for every trigger
the stride's frames (an update wherever a frame differs from what was last sent), all channels off at the
stride's end unless the next trigger has come, a keep-alive whenever nothing else was sent for
:data:`fesgait.device.limits.KEEPALIVE_INTERVAL_MS`, and stop.

Safety (``docs/stimulator.md``, "What the player does on every fault"):

- **Last check before the bytes.**  Every packet is encoded, decoded back from its own bytes, and what the bytes
  would make the device do is checked against the session's checked limits (per channel: its device channel, its
  current, its largest pulse width, its period; and the device's limits) before it is written.  A packet that
  fails is not sent; stimulation is stopped.
- **Stop on every fault**, sent at once and waited for (the device's response time): Ctrl-C (or SIGTERM), an
  error the device reports, an answer that does not come (a lost link), a trigger that does not come within the
  trigger timeout, the end of the trigger input, the maximum session time, or any error of the player itself.  A
  stop that is not acknowledged is retried, then reported as such: the device's own timeout (RehaStim 2:
  1.2 s watchdog; P24: 2 s) is then the last safeguard.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from fesgait.device import sciencemode2, sciencemode4
from fesgait.device.checks import session_maxima
from fesgait.device.commands import ChannelOutput, Command, DevicePacket, ProtocolError
from fesgait.device.limits import DEVICES, KEEPALIVE_INTERVAL_MS, DeviceSpec
from fesgait.device.session import Session

#: Tries of a stop command that is not acknowledged.
STOP_TRIES = 3
#: How long ScienceMode2's announcing Init is waited for [s] (the device repeats it every 500 ms).
CONNECT_TIMEOUT_S = 2.0



#: Signals held back while a packet is written and logged: a Ctrl-C or SIGTERM there is taken right after it.
_HELD_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def _interrupts_held() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM (POSIX, main thread) while a packet is written and logged, so that a packet the
    device got is always in the log: an interrupt between the write and its entry would leave it out.  The write
    is bounded (the serial link's write timeout, 0.5 s), and a held signal is delivered as soon as it returns."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)

class Link(Protocol):
    """A byte link to the device (a serial port, or a dry run)."""

    def write(self, data: bytes) -> None: ...

    def read(self, timeout_s: float) -> bytes: ...


class Clock(Protocol):
    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class Trigger(Protocol):
    """Stride starts: ``wait(deadline)`` returns True at a trigger, False at the deadline; raises
    :class:`TriggerEnded` when no trigger can come any more."""

    def wait(self, deadline: float) -> bool: ...


class Stopped(Exception):
    """Why a session ended.  ``fault`` is False for a planned end (strides done, end of the trigger input)."""

    def __init__(self, reason: str, fault: bool = True):
        super().__init__(reason)
        self.reason = reason
        self.fault = fault


class TriggerEnded(Exception):
    """The trigger input has ended (end of file on a hand switch's input)."""


class RealClock:
    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)


class VirtualClock:
    """A clock that only moves when slept on (dry runs and tests)."""

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)


class CadenceTrigger:
    """A trigger every ``period_s``, the first at once; ``strides`` triggers at most (0: no limit)."""

    def __init__(self, clock: Clock, period_s: float, strides: int = 0):
        self.clock, self.period_s, self.strides = clock, period_s, strides
        self.next_t: float | None = None
        self.count = 0

    def wait(self, deadline: float) -> bool:
        if self.next_t is None:
            self.next_t = self.clock.now()
        if self.strides and self.count >= self.strides:
            self.clock.sleep_until(min(deadline, self.next_t))
            if self.clock.now() >= self.next_t - 1e-9:
                raise TriggerEnded(f"{self.strides} stride{'' if self.strides == 1 else 's'} played")
            return False
        if self.next_t <= deadline:
            self.clock.sleep_until(self.next_t)
            self.next_t += self.period_s
            self.count += 1
            return True
        self.clock.sleep_until(deadline)
        return False


@dataclass
class LogEntry:
    t_s: float
    direction: str
    what: str
    hex: str


@dataclass
class Outcome:
    """How a session ended: reason, whether a fault ended it, whether the stop was acknowledged, strides played."""

    reason: str
    fault: bool
    stop_acknowledged: bool | None
    strides: int
    log: list[LogEntry] = field(default_factory=list)


class _Codec:
    """The protocol of a device: encoding, decoding, the answer of each command."""

    def __init__(self, spec: DeviceSpec):
        if spec.key == "rehastim2":
            self.module: Any = sciencemode2
        elif spec.key == "p24":
            self.module = sciencemode4
        else:
            raise ProtocolError(f"fesgait cannot stream to the {spec.name}: {spec.sources['streamable']}")
        self.number = 0

    def next_number(self) -> int:
        self.number = self.module.next_number(self.number)
        return self.number


class Player:
    """Streams ``session`` over ``link``; see the module docstring.

    Parameters
    ----------
    session
        A session that passed :func:`fesgait.device.checks.session_problems`.
    link, clock, trigger
        Where bytes go, the time, the stride triggers.
    max_session_s
        Stop after this long [s].
    trigger_timeout_s
        Stop when no trigger came for this long while waiting for one [s].
    acknowledged
        Wait for every answer (False for a dry run, which has no device).
    response_s
        How long an answer is waited for [s]; default the device's stated response time (100 ms).
    echo
        Called with each log entry as it happens (a dry run prints them).
    """

    def __init__(self, session: Session, link: Link, clock: Clock, trigger: Trigger, max_session_s: float,
                 trigger_timeout_s: float, acknowledged: bool = True, echo: Any = None,
                 response_s: float | None = None):
        self.session, self.link, self.clock, self.trigger = session, link, clock, trigger
        self.spec = DEVICES[session.device]
        self.codec = _Codec(self.spec)
        self.max_session_s, self.trigger_timeout_s = max_session_s, trigger_timeout_s
        self.acknowledged, self.echo = acknowledged, echo
        self.response_s = self.spec.response_ms / 1000.0 if response_s is None else response_s
        self.limits = {ch.device_channel: (current, top, ch.period_ms)
                       for ch, (current, top) in zip(session.channels, session_maxima(session), strict=True)}
        self.periods = {ch.device_channel: ch.period_ms for ch in session.channels}
        self.log: list[LogEntry] = []
        self.buffer = b""
        self.t_start = 0.0
        self.last_sent = -math.inf
        self.last_outputs: tuple[ChannelOutput, ...] | None = None
        self.strides = 0
        self.initialised = False

    # -- what is sent ----------------------------------------------------------------------------------------------
    def frame_outputs(self, f: int) -> tuple[ChannelOutput, ...]:
        pw = self.session.pulse_width_us[f]
        return tuple(ChannelOutput(ch.device_channel, ch.curve.current_ma if pw[k] > 0 else 0.0, int(pw[k]),
                                   ch.period_ms) for k, ch in enumerate(self.session.channels))

    def off_outputs(self) -> tuple[ChannelOutput, ...]:
        return tuple(ChannelOutput(ch.device_channel, 0.0, 0, ch.period_ms) for ch in self.session.channels)

    def check_packet(self, command: Command, data: bytes) -> None:
        """The last check: what ``data`` would make the device do, against the session's limits."""
        _code, outs = self.codec.module.decode_outputs(data, self.periods)
        if command.kind != "update":
            if outs and command.kind != "init":
                raise Stopped(f"refused to send {command.kind}: its bytes carry channel outputs")
            return
        intended = {o.device_channel: o for o in command.outputs if not o.is_off}
        decoded = {o.device_channel: o for o in outs if not o.is_off}
        if intended.keys() != decoded.keys():
            raise Stopped(f"refused to send {command.describe()}: its bytes enable channels {sorted(decoded)}")
        for ch, o in decoded.items():
            if ch not in self.limits:
                raise Stopped(f"refused to send: device channel {ch} is not one of the session's")
            current, top, period = self.limits[ch]
            want = intended[ch]
            problems = []
            if o.current_ma > current or o.current_ma > self.spec.max_current_ma:
                problems.append(f"{o.current_ma:g} mA above the session's {current:g} mA")
            if o.pulse_width_us > top or o.pulse_width_us > self.spec.max_phase_us:
                problems.append(f"{o.pulse_width_us} us above the session's largest {top:g} us")
            if o.pulse_width_us < self.spec.min_phase_us:
                problems.append(f"{o.pulse_width_us} us below the {self.spec.name}'s {self.spec.min_phase_us} us")
            if abs(o.period_ms - period) > 1e-9:
                problems.append(f"period {o.period_ms:g} ms, the session's is {period:g} ms")
            if (o.current_ma, o.pulse_width_us) != (want.current_ma, want.pulse_width_us):
                problems.append(f"the bytes say {o.current_ma:g} mA {o.pulse_width_us} us, the frame "
                                f"{want.current_ma:g} mA {want.pulse_width_us} us")
            if problems:
                raise Stopped(f"refused to send an update on device channel {ch}: {'; '.join(problems)}")

    def _record(self, direction: str, what: str, data: bytes) -> None:
        entry = LogEntry(round(self.clock.now() - self.t_start, 6), direction, what, data.hex(" "))
        self.log.append(entry)
        if self.echo is not None:
            self.echo(entry)

    def send(self, command: Command) -> None:
        number = self.codec.next_number()
        data = self.codec.module.encode(command, number)
        self.check_packet(command, data)
        with _interrupts_held():
            try:
                self.link.write(data)
            except OSError as exc:
                raise Stopped(f"lost link: writing {command.kind} failed ({exc})") from None
            self.last_sent = self.clock.now()
            self._record("sent", command.describe(), data)
        ack = self.codec.module.ACKS[command.kind]
        if ack is not None and self.acknowledged:
            self._expect(ack, command.kind)

    def _packets(self, timeout_s: float) -> list[DevicePacket]:
        try:
            self.buffer += self.link.read(timeout_s)
        except OSError as exc:
            raise Stopped(f"lost link: reading failed ({exc})") from None
        try:
            packets, self.buffer = self.codec.module.split_packets(self.buffer)
        except ProtocolError as exc:
            self.buffer = b""
            raise Stopped(f"the device sent a broken packet ({exc})") from None
        for p in packets:
            self._record("received", f"command {p.command} number {p.number} data {p.data.hex(' ')}", b"")
        return packets

    def _expect(self, ack: int, kind: str) -> None:
        deadline = self.clock.now() + self.response_s
        while True:
            remaining = deadline - self.clock.now()
            if remaining <= 0:
                raise Stopped(f"lost link: no answer to {kind} within {1000.0 * self.response_s:g} ms")
            for p in self._packets(remaining):
                if self.spec.key == "rehastim2" and p.command == sciencemode2.INIT:
                    continue  # an Init still on its way after InitAck
                problem = self.codec.module.result_problem(ack, p)
                if problem is None:
                    return
                if p.command == ack or p.command in (sciencemode2.STIMULATION_ERROR, sciencemode4.GENERAL_ERROR,
                                                     sciencemode4.UNKNOWN_COMMAND):
                    raise Stopped(f"the device answered {kind} with {problem}")

    def _poll(self) -> None:
        """Spontaneous packets: a ScienceMode2 StimulationError stops the session."""
        if not self.acknowledged:
            return
        for p in self._packets(0.0):
            if self.spec.key == "rehastim2" and p.command == sciencemode2.STIMULATION_ERROR:
                raise Stopped(f"the device reported a {sciencemode2.result_problem(-1, p)}")

    # -- time ------------------------------------------------------------------------------------------------------
    def _check_time(self) -> None:
        if self.clock.now() - self.t_start >= self.max_session_s:
            raise Stopped(f"the maximum session time ({self.max_session_s:g} s) was reached", fault=False)

    def idle_until(self, t: float, watch_trigger: bool) -> bool:
        """Keep the link alive until ``t``; True if a trigger came first (only when ``watch_trigger``)."""
        keep = KEEPALIVE_INTERVAL_MS / 1000.0
        while True:
            self._check_time()
            now = self.clock.now()
            if now >= t - 1e-9:
                return False
            if now - self.last_sent >= keep - 1e-9:
                self.send(Command("keepalive"))
                continue
            deadline = min(t, self.last_sent + keep, self.t_start + self.max_session_s)
            if watch_trigger:
                if self.trigger.wait(deadline):
                    return True
            else:
                self.clock.sleep_until(deadline)
            self._poll()

    def update(self, outputs: tuple[ChannelOutput, ...]) -> None:
        if outputs != self.last_outputs:
            self.send(Command("update", outputs))
            self.last_outputs = outputs

    # -- the session -----------------------------------------------------------------------------------------------
    def connect(self) -> None:
        if self.spec.key != "rehastim2":
            return
        if self.acknowledged:
            deadline = self.clock.now() + CONNECT_TIMEOUT_S
            while True:
                remaining = deadline - self.clock.now()
                if remaining <= 0:
                    raise Stopped(f"no Init from the {self.spec.name} within {CONNECT_TIMEOUT_S:g} s (is it in "
                                  "ScienceMode2, and is this its port?)")
                packets = [p for p in self._packets(remaining) if p.command == sciencemode2.INIT]
                if packets:
                    if packets[-1].data[:1] != bytes([sciencemode2.VERSION]):
                        raise Stopped(f"the {self.spec.name} speaks ScienceMode2 version {packets[-1].data[:1].hex()}"
                                      f", fesgait speaks {sciencemode2.VERSION}")
                    self.codec.number = (packets[-1].number - 1) % 256  # InitAck echoes the Init's number
                    break
        self.send(Command("connect"))

    def play(self) -> Outcome:
        """Run until a stop; returns the :class:`Outcome` (the stop is always attempted)."""
        self.t_start = self.clock.now()
        reason, fault = "ended", True
        try:
            self.connect()
            self.send(Command("init", self.off_outputs()))
            self.initialised = True
            self.last_outputs = self.off_outputs()  # nothing stimulates after init until the first update
            self._strides()
        except Stopped as exc:
            reason, fault = exc.reason, exc.fault
        except TriggerEnded as exc:
            reason, fault = str(exc), False
        except KeyboardInterrupt:
            reason, fault = "interrupted (Ctrl-C)", True
        except Exception as exc:  # any error of the player itself must still stop the stimulation
            reason, fault = f"internal error: {type(exc).__name__}: {exc}", True
        acknowledged = self.stop()
        return Outcome(reason, fault, acknowledged, self.strides, self.log)

    def _strides(self) -> None:
        edges_s = self.session.frame_edges_ms / 1000.0
        n = self.session.pulse_width_us.shape[0]
        outputs = [self.frame_outputs(f) for f in range(n)]
        while True:
            wait_start = self.clock.now()
            if not self.idle_until(wait_start + self.trigger_timeout_s, watch_trigger=True):
                raise Stopped(f"no trigger for {self.trigger_timeout_s:g} s: stimulation stopped")
            triggered = True
            while triggered:
                triggered = False
                self.strides += 1
                t0 = self.clock.now()
                for f in range(n):
                    self.update(outputs[f])
                    if self.idle_until(t0 + edges_s[f + 1], watch_trigger=True):
                        triggered = True
                        break
            self.update(self.off_outputs())

    def stop(self) -> bool | None:
        """Send stop until acknowledged (:data:`STOP_TRIES`); True when acknowledged, None for a dry run."""
        for _ in range(STOP_TRIES):
            try:
                self.send(Command("stop"))
                return True if self.acknowledged else None
            except Stopped:
                continue
            except KeyboardInterrupt:
                continue
        return False


def log_document(outcome: Outcome, provenance: dict[str, Any]) -> dict[str, Any]:
    """The log written beside the session."""
    return {"format": "fesgait-stimulation-log", "format_version": "1", "provenance": provenance,
            "outcome": {"reason": outcome.reason, "fault": outcome.fault,
                        "stop_acknowledged": outcome.stop_acknowledged, "strides": outcome.strides},
            "entries": [{"t_s": e.t_s, "direction": e.direction, "what": e.what, "bytes": e.hex}
                        for e in outcome.log]}


def levels_summary(session: Session) -> list[str]:
    """One line per channel for the start of a run: what it will deliver at most."""
    lines = []
    for ch, (current, top) in zip(session.channels, session_maxima(session), strict=True):
        on = int(np.count_nonzero(session.pulse_width_us[:, session.channels.index(ch)]))
        lines.append(f"{ch.label} on device channel {ch.device_channel}: {current:g} mA, up to {top:g} us, "
                     f"{1000.0 / ch.period_ms:g} Hz, on in {on} of {session.pulse_width_us.shape[0]} frames"
                     + ("" if ch.curve.measured else " (UNMEASURED recruitment curve)"))
    return lines
