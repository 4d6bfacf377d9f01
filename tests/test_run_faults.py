"""``robotinho run`` with the wide camera pulled out mid-run and plugged back in: the agent
keeps running, the microphone carries on, the camera is reopened and the robot ends relaxed."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.cli.main import build_parser
from app.cli.run import run
from app.logs.reader import LogReader
from app.sim.signals import speech_like
from config import load_config
from hardware.emulators.board import BoardEmulator
from hardware.joints import ActuatorTable
from perception.microphone import write_wav
from tests.test_replay import media  # noqa: F401 - the fixture

pytestmark = [pytest.mark.slow, pytest.mark.realtime]  # end to end, in real time

pytest.importorskip("skimage")

DURATION_S = 6.0
OUTAGE_S = 1.0


class UsbCamera:
    """A camera that can be unplugged: while plugged, its captures play a video file at
    25 fps (looping); unplugged, reads fail (``error``: raise cv2.error) and opening fails."""

    def __init__(self, video: Path, error: bool) -> None:
        self.video = video
        self.error = error
        self.plugged = threading.Event()
        self.plugged.set()
        self.served = 0  # frames delivered by all its captures
        self.opens = 0  # successful opens

    def open(self, device: str | int) -> UsbCapture:
        """The ``opener`` handed to VideoCaptureSource."""
        return UsbCapture(self)


class UsbCapture:
    """One ``cv2.VideoCapture``-like handle on a UsbCamera."""

    def __init__(self, camera: UsbCamera) -> None:
        self.camera = camera
        self._cap: cv2.VideoCapture | None = None
        if camera.plugged.is_set():
            self._cap = cv2.VideoCapture(str(camera.video))
            camera.opens += 1
        self._next = time.monotonic()

    def isOpened(self) -> bool:  # noqa: N802 - the cv2.VideoCapture name
        return self._cap is not None and self._cap.isOpened()

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self._cap is None or not self.camera.plugged.is_set():
            if self.camera.error:
                raise cv2.error("camera unplugged")
            return False, None
        time.sleep(max(0.0, self._next - time.monotonic()))
        self._next += 1 / 25
        ok, image = self._cap.read()
        if not ok:  # the end of the video: play it again
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, image = self._cap.read()
        if ok:
            self.camera.served += 1
        return ok, image

    def release(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


@pytest.fixture(scope="module")
def long_audio(tmp_path_factory) -> Path:
    """A stereo WAV longer than the run, so the microphone never runs dry during it."""
    fs = 16000
    voice, _ = speech_like(DURATION_S + 2.0, fs, np.random.default_rng(1))
    stereo = np.stack([voice[3:], voice[:-3]], axis=1).astype(np.float32)
    path = tmp_path_factory.mktemp("audio") / "mics.wav"
    write_wav(path, stereo, fs)
    return path


def _unplug_then_replug(camera: UsbCamera, times: dict[str, float], stop: threading.Event
                        ) -> None:
    """After two seconds of frames, pull the camera for OUTAGE_S, then plug it back: two
    seconds, since the detector's first inferences are slow and a loaded machine logs few."""
    deadline = time.monotonic() + 10.0
    while camera.served < 50 and time.monotonic() < deadline and not stop.is_set():
        stop.wait(0.01)
    camera.plugged.clear()
    times["unplugged"] = time.monotonic()
    stop.wait(OUTAGE_S)
    camera.plugged.set()
    times["plugged"] = time.monotonic()


@pytest.mark.parametrize("error", [False, True], ids=["stops-delivering", "raises"])
def test_camera_pulled_mid_run(media, long_audio: Path, tmp_path: Path, capsys,  # noqa: F811
                               error: bool) -> None:
    cfg = load_config()
    table = ActuatorTable.from_config(cfg)
    camera = UsbCamera(media["wide"], error)
    times: dict[str, float] = {}
    stop = threading.Event()
    log = tmp_path / "live.mcap"
    with BoardEmulator(table, cfg.control_period_s) as emu:
        args = build_parser().parse_args([
            "run", "--wide", "usb:wide", "--no-narrow", "--audio-file", str(long_audio),
            "--port", emu.port, "--duration", str(DURATION_S), "--record", str(log)])
        fault = threading.Thread(target=_unplug_then_replug, args=(camera, times, stop))
        fault.start()
        start = time.monotonic()
        try:
            status = run(args, cfg, camera_opener=camera.open)
        finally:
            stop.set()
            fault.join()
        end = time.monotonic()
        deadline = time.monotonic() + 2.0  # the emulator thread applies the last relax
        while not emu.snapshot()[2] and time.monotonic() < deadline:
            time.sleep(0.01)
        positions, _, relaxed, _ = emu.snapshot()
    out, err = capsys.readouterr()
    assert status == 0, err
    assert end - start >= DURATION_S  # the loop ran its whole duration
    cycles = int(out.split("loop: ")[1].split(" cycles")[0])
    assert cycles == int(DURATION_S / cfg.control_period_s)
    assert "camera wide: 'usb:wide' vanished; reopening" in err
    assert "camera wide: 'usb:wide' reopened" in err
    assert "camera reopens wide 1" in out
    assert camera.opens == 2  # the first open and the reopen
    assert relaxed  # at the end: walked to neutral, then relaxed
    for k, n in enumerate(table.neutral_rad):
        assert positions[k] == pytest.approx(n, abs=0.02)

    reader = LogReader(log)
    images, audio = [], []
    for m in reader:
        if m.topic == "/camera/wide/image":
            images.append(m.stamp_s)
        elif m.topic == "/audio":
            audio.append(m.stamp_s)
    assert reader.damage is None
    off, on = times["unplugged"], times["plugged"]
    # loose counts: the perception thread takes only the newest frame, and on a loaded
    # machine face detection leaves it few
    assert sum(t < off for t in images) >= 3  # frames before the drop ...
    assert not [t for t in images if off + 0.1 < t < on]  # ... none while pulled ...
    assert sum(t > on for t in images) >= 3  # ... and they resume once it is back
    block_s = 0.02  # the microphone carried on through the outage and after it
    assert sum(off < t < on for t in audio) >= 0.5 * OUTAGE_S / block_s
    assert sum(t > on for t in audio) >= 0.5 * (end - on - 1.0) / block_s
