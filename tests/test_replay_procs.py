"""A log's replay on detector processes decides as the replay on threads: the same summary and
the same decisions and tracks, on one process or two; a worker that fails is reported."""

from __future__ import annotations

from pathlib import Path

import pytest

from app.runtime.sinks import FramesRecord


class _FramesSink:
    """Takes the annotated frames, so the replay decodes its images on threads."""

    takes = (FramesRecord,)

    def put(self, record: object) -> None:
        pass

    def close(self) -> None:
        pass


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory) -> Path:
    from app.runtime.sinks import log_sink
    from app.sim.simulation import Simulation
    from app.sim.world import World, load_world
    from config import load_config

    log = tmp_path_factory.mktemp("log") / "sim.mcap"
    sim = Simulation(load_config(), World(load_world(None), repeat=True), seed=0,
                     sinks=[log_sink(str(log), None, "virtual")])
    sim.run(4.0)  # the head turns: the mouth tracker needs the camera's rotation
    sim.agent.close()
    return log


def _replay(log: Path, out: Path, workers: int, sinks: list) -> tuple[dict, str, str]:
    from app.logs.reader import LogReader
    from app.runtime.offline import replay_log
    from config import load_config

    out.mkdir()
    result = replay_log(load_config(), LogReader(log), out, video=False, workers=workers,
                        sinks=sinks)
    return (result, (out / "decisions.csv").read_text(), (out / "tracks.csv").read_text())


def test_processes_give_the_threads_result(sim_log: Path, tmp_path: Path) -> None:
    threads = _replay(sim_log, tmp_path / "threads", 2, [_FramesSink()])
    two = _replay(sim_log, tmp_path / "two", 2, [])
    one = _replay(sim_log, tmp_path / "one", 1, [])
    assert threads[0]["frames"] > 150 and threads[0]["detections"] > 0
    assert two == threads
    assert one == threads


def test_a_worker_that_cannot_load_its_model_is_reported(tmp_path: Path) -> None:
    from dataclasses import replace

    from app.runtime.detect_procs import DetectorProcesses
    from config import load_config
    from perception.errors import DetectorError

    cfg = load_config()
    cfg = replace(cfg, faces=replace(cfg.faces, model_path=str(tmp_path / "none.onnx")))
    with pytest.raises(DetectorError, match="none.onnx"):
        DetectorProcesses(cfg, 2)


def test_audio_blocks_sent_in_batches_answer_as_block_by_block() -> None:
    """Blocks go to the audio worker AUDIO_BATCH at a time; each future gives its own block's
    result, and one of a batch not yet full sends the batch when asked for."""
    import numpy as np

    from app.runtime.detect_procs import AUDIO_BATCH, DetectorProcesses
    from app.runtime.proc_worker import audio_analysers
    from config import load_config

    cfg = load_config()
    rng = np.random.default_rng(0)
    t = np.arange(320) / cfg.microphones.sample_rate_hz
    tone = 0.2 * np.sin(2 * np.pi * 180.0 * t)
    blocks = [np.stack([tone + rng.normal(0, 0.01, 320), np.roll(tone, 3)], axis=1)
              .astype(np.float32) for _ in range(2 * AUDIO_BATCH + 3)]
    vad, doa = audio_analysers(cfg)
    expected = []
    for b in blocks:
        v = vad.step(b)
        expected.append((v, doa.step(b, voiced=v.voiced)))
    with DetectorProcesses(cfg, 1) as procs:
        futures = [procs.audio(b) for b in blocks]
        assert not futures[-1].done()  # the last 3 wait for a full batch ...
        got = [f.result(timeout=60) for f in reversed(futures)][::-1]  # ... or to be asked
    assert repr(got) == repr(expected)


def test_a_worker_told_ctrl_c_goes_on_answering() -> None:
    """Ctrl-C in a terminal reaches the whole process group; the replay ends in order, so
    its workers must answer until they are closed."""
    import os
    import signal

    import numpy as np

    from app.runtime.detect_procs import DetectorProcesses
    from config import load_config

    cfg = load_config()
    # the workers start with Ctrl-C at Python's default, as from a terminal (a shell's
    # background job would have them ignore it already)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        procs = DetectorProcesses(cfg, 1)
    finally:
        signal.signal(signal.SIGINT, before)
    with procs:
        for worker in procs._workers:
            os.kill(worker.process.pid, signal.SIGINT)
        image = np.full((582, 765, 3), 128, np.uint8)
        dets, scores = procs.submit("wide", 0.0, image, None).result(timeout=30)
        assert dets == [] and scores == []
        vad, _doa = procs.audio(np.zeros((320, 2), np.float32)).result(timeout=30)
        assert not vad.voiced
        assert all(w.process.is_alive() for w in procs._workers)
