"""The simulated cameras' latency: a frame pair's faces reach the pipeline
``camera_latency_s`` after it was taken (the first loop cycle at or past it), what was heard
after it waits for it, and nothing reaches the belief out of order."""

from __future__ import annotations

from dataclasses import replace

import pytest

from app.sim.simulation import Simulation
from app.sim.world import World, WorldSpec, load_world
from config import ConfigError, load_config
from config.validate import build


def _deliveries(latency_s: float, seconds: float = 1.2) -> tuple[Simulation, list, list]:
    """A short run of the bundled world: (taken, reached) per frame pair, and the stamps of
    the audio blocks and frame pairs in the order the pipeline got them."""
    spec = replace(load_world(None), camera_latency_s=latency_s)
    sim = Simulation(load_config(), World(spec), seed=1)
    frames: list[tuple[float, float]] = []
    order: list[tuple[str, float]] = []
    seen = sim.agent.frames
    heard = sim.agent.audio

    def frames_in(t_s, *args, **kw):
        frames.append((t_s, sim.clock.now()))
        order.append(("frames", t_s))
        return seen(t_s, *args, **kw)

    def audio_in(block, *args, **kw):
        order.append(("audio", block.stamp_s + block.duration_s))
        return heard(block, *args, **kw)

    sim.agent.frames = frames_in  # type: ignore[method-assign]
    sim.agent.audio = audio_in  # type: ignore[method-assign]
    sim.run(seconds)
    return sim, frames, order


@pytest.mark.parametrize("latency_s", [0.0, 0.03, 0.05])
def test_faces_reach_the_pipeline_after_the_camera_latency_in_the_order_taken(
        latency_s: float) -> None:
    sim, frames, order = _deliveries(latency_s)
    period = sim.period
    assert len(frames) >= 25
    for taken, reached in frames:
        assert latency_s - 1e-9 <= reached - taken < latency_s + period - 1e-9
    # what the microphones heard and the cameras took reaches the pipeline in that order:
    # a block ending by a frame's time before the frame, the later ones after it
    ends = [t for _, t in order]
    assert ends == sorted(ends)
    assert sim.pipeline.belief.counts["stale"] == 0
    assert sim.pipeline.counts.frames == 2 * len(frames)


def test_a_latency_is_given_in_the_world_and_checked() -> None:
    assert load_world(None).camera_latency_s == pytest.approx(0.03)
    with pytest.raises(ConfigError, match="camera_latency_s"):
        build(WorldSpec, {"name": "x", "duration_s": 1.0, "camera_latency_s": -0.01}, "world")
