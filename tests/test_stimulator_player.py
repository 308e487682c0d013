"""``fesgait stimulate`` against a fake stimulator on a pseudo-terminal (tests/fake_stimulator.py): no hardware.

The exact bytes of an init, three updates and a stop for four channels (P24 and RehaStim 2); Ctrl-C in the middle
of a session still sends the stop and waits for its answer; a lost link, a device error, a trigger that stops
coming and the maximum session time stop stimulation; the keep-alive is kept; a packet above the session's limits
is never written; a session edited beyond the limits is refused before the port is opened.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from _stimulator_support import write_program, write_subject
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.device import sciencemode2, sciencemode4
from fesgait.device.build import SessionOptions, build_session
from fesgait.device.commands import ChannelOutput, Command
from fesgait.device.limits import KEEPALIVE_INTERVAL_MS
from fesgait.device.links import SerialLink
from fesgait.device.player import CadenceTrigger, Player, RealClock
from fesgait.device.session import Curve, Session
from fesgait.errors import ExitCode
from fesgait.model.params import CHANNELS

pytest.importorskip("serial")
pytest.importorskip("science_mode_4")
pytest.importorskip("pysciencemode")
from fake_stimulator import FakeStimulator

runner = CliRunner()
#: Three frames of 40 ms: two that stimulate, then all off.
LEVELS = np.array([[0.5, 0.0, 0.0, 1.0], [0.5, 0.8, 0.3, 0.0], [0.0, 0.0, 0.0, 0.0]])
CURRENTS = (20.0, 40.0, 60.0, 80.0)


def small_session(device: str, levels: np.ndarray = LEVELS, stride_ms: float = 120.0) -> Session:
    curves = {c: Curve(60.0, 300.0, i, True) for c, i in zip(CHANNELS, CURRENTS, strict=True)}
    opts = SessionOptions(device, 25.0, 40.0, 0.0, 0.0, {c: k + 1 for k, c in enumerate(CHANNELS)}, {})
    return build_session(levels, stride_ms, 60.0, 0.05, curves, opts)


#: The answer wait of the tests that are not about a lost link: generous, as the suite runs beside other work.
RESPONSE_S = 2.0


def play(fake: FakeStimulator, session: Session, strides: int = 1, max_s: float = 30.0,
         trigger_timeout_s: float = 5.0, response_s: float = RESPONSE_S) -> tuple[Player, object]:
    module = sciencemode2 if session.device == "rehastim2" else sciencemode4
    link = SerialLink(fake.port, module.BAUD_RATE, even_parity=session.device == "rehastim2")
    clock = RealClock()
    player = Player(session, link, clock, CadenceTrigger(clock, session.stride_ms / 1000.0, strides), max_s,
                    trigger_timeout_s, response_s=response_s)
    try:
        outcome = player.play()
    finally:
        link.close()
    time.sleep(0.05)
    return player, outcome


def test_p24_exact_bytes_of_init_three_updates_and_stop() -> None:
    with FakeStimulator("sm4") as fake:
        _, outcome = play(fake, small_session("p24"))
    assert outcome.reason == "1 stride played" and outcome.stop_acknowledged is True  # type: ignore[attr-defined]
    assert [r.raw.hex(" ") for r in fake.received] == [
        # Ml_init, packet 1: stop on all errors
        "f0 81 55 81 58 81 b9 81 c8 04 1e 01 0f",
        # Ml_update 2: KF (ch 1) 20 mA 180 us and HE (ch 4) 80 mA 300 us, 40 ms period, two points each
        "f0 81 55 81 76 81 db 81 b7 08 20 09 10 00 a0 0b 45 50 00 0b 44 10 00 10 00 a0 12 c7 30 00 12 c2 30 00 0f",
        # Ml_update 3: KF 20 mA 180 us, KE 40 mA 252 us, HF 60 mA 132 us (bytes 0xf0 stuffed as 81 a5)
        "f0 81 55 81 64 81 aa 81 88 0c 20 07 10 00 a0 0b 45 50 00 0b 44 10 00 10 00 a0 81 5a c5 81 a5 00 81 5a c3 "
        "70 00 10 00 a0 08 46 90 00 08 42 d0 00 0f",
        # Ml_update 4: no channel enabled
        "f0 81 55 81 58 81 10 81 d0 10 20 00 0f",
        # Ml_stop 5
        "f0 81 55 81 59 81 9e 81 c2 14 22 0f",
    ]


def test_rehastim2_exact_bytes_of_connect_init_three_updates_and_stop() -> None:
    with FakeStimulator("sm2") as fake:
        _, outcome = play(fake, small_session("rehastim2"))
    assert outcome.stop_acknowledged is True  # type: ignore[attr-defined]
    assert [r.raw.hex(" ") for r in fake.received] == [
        "f0 81 69 81 56 07 02 00 0f",  # InitAck, echoing the device's Init number 7
        "f0 81 9a 81 5f 08 1e 00 81 5a 00 0d 00 4e 00 0f",  # InitChannelListMode: channels 1-4, 40 ms
        "f0 81 8a 81 47 09 20 00 00 b4 14 00 00 00 00 00 00 00 00 00 01 2c 50 0f",
        # packet number 10 (0x0a) is skipped; this packet's stuffed checksum is the stuffing byte itself
        "f0 81 81 81 47 0b 20 00 00 b4 14 00 00 fc 28 00 00 84 3c 00 00 00 00 0f",
        "f0 81 6d 81 47 0c 20 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 0f",  # all channels 0 mA
        "f0 81 52 81 57 0d 22 0f",  # StopChannelListMode
    ]


def test_packets_whose_stuffed_checksum_is_the_stop_byte_are_read_whole() -> None:
    found = 0
    for n in range(256):
        if n in sciencemode2.SKIPPED_NUMBERS:
            continue
        data = sciencemode2.encode(Command("update", (ChannelOutput(1, 80.0, 200, 40.0),)), n)
        found += data[2] == sciencemode2.STOP
        packets, rest = sciencemode2.split_packets(data + data[:3])
        assert len(packets) == 1 and packets[0].number == n and rest == data[:3]
    assert found > 0


def test_a_lost_link_stops_within_the_response_time() -> None:
    levels = np.tile(LEVELS[:2], (10, 1))
    with FakeStimulator("sm4", answer_updates=3) as fake:
        t0 = time.monotonic()
        _, outcome = play(fake, small_session("p24", levels, 800.0), response_s=0.1)  # the P24's 100 ms
        took = time.monotonic() - t0
    assert outcome.reason == "lost link: no answer to update within 100 ms"  # type: ignore[attr-defined]
    assert outcome.stop_acknowledged is False  # type: ignore[attr-defined]
    assert fake.commands()[-1] == sciencemode4.ML_STOP and fake.commands().count(sciencemode4.ML_STOP) == 3
    assert took < 1.5


@pytest.mark.parametrize(("protocol", "device", "code", "said"), [
    ("sm4", "p24", 10, "result 10 (electrode error)"), ("sm2", "rehastim2", -2, "result -2 (parameter error)")])
def test_a_device_error_stops_stimulation(protocol: str, device: str, code: int, said: str) -> None:
    with FakeStimulator(protocol, update_result=code) as fake:
        _, outcome = play(fake, small_session(device))
    assert outcome.reason == f"the device answered update with {said}"  # type: ignore[attr-defined]
    assert outcome.stop_acknowledged is True  # type: ignore[attr-defined]
    stop = sciencemode4.ML_STOP if protocol == "sm4" else sciencemode2.STOP_CLM
    assert fake.commands()[-1] == stop


def test_an_electrode_error_the_rehastim2_reports_on_its_own_stops_stimulation() -> None:
    held = np.array([[0.5, 0.0, 0.0, 0.0]] * 20)
    with FakeStimulator("sm2", stimulation_error_after=1) as fake:
        _, outcome = play(fake, small_session("rehastim2", held, 800.0))
    assert outcome.reason == "the device reported a stimulation error: electrode error"  # type: ignore[attr-defined]
    assert outcome.stop_acknowledged is True and fake.commands()[-1] == sciencemode2.STOP_CLM  # type: ignore[attr-defined]


def test_keepalive_is_kept_while_a_frame_is_held() -> None:
    held = np.array([[0.5, 0.0, 0.0, 0.0]] * 50)  # 2 s of one unchanged frame: one update, then keep-alives
    with FakeStimulator("sm4") as fake:
        play(fake, small_session("p24", held, 2000.0))
    times = [r.t for r in fake.received]
    assert fake.commands().count(sciencemode4.ML_GET_CURRENT_DATA) >= 3
    gaps = np.diff(times)
    assert max(gaps) < 1.0 < 2.0  # the P24 stops after 2 s without a packet; the player sends one every 0.5 s
    assert float(np.median(gaps)) == pytest.approx(KEEPALIVE_INTERVAL_MS / 1000.0, abs=0.1)


def test_the_maximum_session_time_stops_the_session() -> None:
    with FakeStimulator("sm4") as fake:
        _, outcome = play(fake, small_session("p24"), strides=0, max_s=0.5)
    assert outcome.reason == "the maximum session time (0.5 s) was reached"  # type: ignore[attr-defined]
    assert not outcome.fault and outcome.stop_acknowledged is True  # type: ignore[attr-defined]


def test_a_stalled_trigger_stops_stimulation(tmp_path: Path) -> None:
    from fesgait.device.links import LineTrigger
    read_fd, write_fd = os.pipe()
    os.write(write_fd, b"\n")  # one heel strike, then the hand switch stays silent
    session = small_session("p24")
    with FakeStimulator("sm4") as fake, os.fdopen(read_fd) as stream:
        link = SerialLink(fake.port, sciencemode4.BAUD_RATE, even_parity=False)
        clock = RealClock()
        outcome = Player(session, link, clock, LineTrigger(clock, stream), 30.0, 0.3, response_s=RESPONSE_S).play()
        link.close()
    os.close(write_fd)
    assert outcome.reason == "no trigger for 0.3 s: stimulation stopped" and outcome.strides == 1
    assert outcome.stop_acknowledged is True


def test_a_packet_above_the_sessions_limits_is_never_written() -> None:
    session = small_session("p24")
    with FakeStimulator("sm4") as fake:
        link = SerialLink(fake.port, sciencemode4.BAUD_RATE, even_parity=False)
        clock = RealClock()
        player = Player(session, link, clock, CadenceTrigger(clock, 0.12, 1), 30.0, 5.0, response_s=RESPONSE_S)
        session.pulse_width_us[1, 1] = 400.0  # changed after the checks: above KE's 252 us
        outcome = player.play()
        link.close()
        time.sleep(0.05)
    assert outcome.reason.startswith("refused to send an update on device channel 2: 400 us above the session's "
                                     "largest 252 us")
    assert fake.commands() == [sciencemode4.ML_INIT, sciencemode4.ML_UPDATE, sciencemode4.ML_STOP]
    assert outcome.stop_acknowledged is True


def _exported(tmp_path: Path, device: str = "p24") -> Path:
    out = tmp_path / "session.json"
    res = runner.invoke(app, ["export", str(write_program(tmp_path)), str(write_subject(tmp_path)), "--device",
                              device, "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    return out


def test_ctrl_c_mid_session_still_sends_the_stop(tmp_path: Path) -> None:
    session = _exported(tmp_path)
    with FakeStimulator("sm4") as fake:
        proc = subprocess.Popen([sys.executable, "-m", "fesgait", "stimulate", str(session), "--port", fake.port,
                                 "--trigger", "cadence", "--response-timeout-ms", "1000"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 30.0
        while fake.commands().count(sciencemode4.ML_UPDATE) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        interrupted = time.monotonic() - fake.t0
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        time.sleep(0.05)
    assert proc.returncode == ExitCode.INTERRUPTED, err
    assert "interrupted (Ctrl-C) (stop acknowledged)" in " ".join(err.split())
    stops = [r for r in fake.received if r.command == sciencemode4.ML_STOP]
    # measured: 0.5-0.6 ms from the signal to the stop at the device; the bound leaves room for a loaded machine
    assert len(stops) == 1 and stops[0].t - interrupted < 0.5
    assert fake.received[-1].command == sciencemode4.ML_STOP
    log = json.loads((tmp_path / "session.log.json").read_text())
    assert log["outcome"]["stop_acknowledged"] is True
    entries = log["entries"]
    sent = [i for i, e in enumerate(entries) if e["direction"] == "sent"]
    assert entries[sent[-1]]["what"] == "stop" and [entries[i]["what"] for i in sent].count("stop") == 1
    (stop,), _ = sciencemode4.split_packets(bytes.fromhex(entries[sent[-1]]["bytes"]))
    after = [_answer(e["what"]) for e in entries[sent[-1] + 1:]]
    # the stop's answer is the last packet read; before it at most the answer to the one packet sent before the stop
    # (Ctrl-C while the last update's answer was awaited leaves that answer to be read with the stop's)
    assert after[-1] == (sciencemode4.ML_STOP_ACK, stop.number, "00")
    asked = {(r.command + 1, r.number) for r in fake.received[:-1]}
    assert len(after) <= 2 and all(a[:2] in asked for a in after[:-1])
    assert log["provenance"]["session_sha256"]


def _answer(what: str) -> tuple[int, int, str]:
    """Command, packet number and data of a received entry of the log (``command 33 number 4 data 00``)."""
    m = re.fullmatch(r"command (\d+) number (\d+) data ?(.*)", what)
    assert m is not None, what
    return int(m[1]), int(m[2]), m[3]


def test_an_edited_session_is_refused_before_the_port_opens(tmp_path: Path) -> None:
    session = _exported(tmp_path)
    doc = json.loads(session.read_text())
    doc["channels"]["knee_flexor"]["current_ma"] = 140.0
    session.write_text(json.dumps(doc))
    res = runner.invoke(app, ["stimulate", str(session), "--port", str(tmp_path / "no-such-port")])
    assert res.exit_code == ExitCode.BAD_INPUT
    text = " ".join(res.output.split())
    assert "current 140 mA is above the P24's 130 mA" in text and "no-such-port" not in text
    assert not (tmp_path / "session.log.json").exists()


def test_a_port_that_cannot_be_opened_is_exit_2_and_writes_no_log(tmp_path: Path) -> None:
    session = _exported(tmp_path)
    res = runner.invoke(app, ["stimulate", str(session), "--port", str(tmp_path / "no-such-port")])
    assert res.exit_code == ExitCode.BAD_INPUT
    assert "--port: cannot open" in " ".join(res.output.split())
    assert not (tmp_path / "session.log.json").exists()


def test_dry_run_prints_the_stream_and_opens_no_port(tmp_path: Path) -> None:
    session = _exported(tmp_path, "rehastim2")
    res = runner.invoke(app, ["stimulate", str(session), "--dry-run", "--strides", "1"])
    assert res.exit_code == ExitCode.OK, res.output
    assert "update: ch1 off, ch2 80 mA 252 us, ch3 off, ch4 80 mA 300 us" in res.output
    assert res.output.count(" sent ") >= 5 and "stopped after 1 stride: 1 stride played (dry run)" in res.output
    assert not (tmp_path / "session.log.json").exists()


def test_foot_switch_and_the_rehamove3_are_refused_with_the_reason(tmp_path: Path) -> None:
    session = _exported(tmp_path)
    res = runner.invoke(app, ["stimulate", str(session), "--dry-run", "--trigger", "foot-switch"])
    assert res.exit_code == ExitCode.BAD_INPUT and "passes a foot switch's state to the host" in res.output
    rm3 = tmp_path / "rm3"
    rm3.mkdir()
    res = runner.invoke(app, ["stimulate", str(_exported(rm3, "rehamove3")), "--dry-run"])
    assert res.exit_code == ExitCode.BAD_INPUT and "the wire format of ScienceMode3 is not published" in res.output
