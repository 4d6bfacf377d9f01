"""The belief on the synthetic scenarios: the generator itself, identities through crossings
and absences, the unseen speaker, metric bounds, and the benchmark's report."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from app.bench.belief import bench_belief, lines
from app.sim.scenarios import (
    FaceBatch,
    SensorModel,
    generate,
    microphone_pose,
    run_belief,
    scenario,
    standard_scenarios,
)
from attention.belief import Belief
from attention.measurement_models import cone_hx
from attention.metrics import tracking_metrics
from config import load_config
from perception.measurements import SoundMeasurement

CFG = load_config()


@cache
def events(name: str, seed: int = 0) -> tuple:
    return tuple(generate(CFG, scenario(name), seed))


@cache
def run(name: str, seed: int = 0):
    return run_belief(CFG, events(name, seed), scenario_truth=scenario(name))


def test_generator_is_deterministic_and_in_stamp_order() -> None:
    a, b = events("crossing"), tuple(generate(CFG, scenario("crossing"), 0))
    assert [(t, type(e)) for t, e in a] == [(t, type(e)) for t, e in b]
    assert all(ea == eb for (_, ea), (_, eb) in zip(a, b))
    c = generate(CFG, scenario("crossing"), 1)
    assert any(ea != ec for (_, ea), (_, ec) in zip(a, c))
    stamps = [t for t, _ in a]
    assert stamps == sorted(stamps)
    faces = [e for _, e in a if isinstance(e, FaceBatch)]
    sounds = [e for _, e in a if isinstance(e, SoundMeasurement)]
    assert len(faces) == pytest.approx(9.0 * 20, abs=2)  # 20 Hz, both cameras per batch
    assert len(sounds) == pytest.approx(9.0 * 50, abs=2)
    assert all({v.camera for v in f.views} == {"wide", "narrow"} for f in faces)


def test_faces_come_from_people_in_view_with_the_stated_noise() -> None:
    sc = scenario("standing")
    z = []
    false = 0
    for _, e in generate(CFG, sc, 3, SensorModel(false_positives_per_frame=0.2)):
        if not isinstance(e, FaceBatch):
            continue
        views = {v.camera: v for v in e.views}
        for m, pid in zip(e.measurements, e.person_ids):
            if pid is None:
                false += 1
                continue
            p = np.asarray(sc.truth(e.stamp_s)[pid])
            assert views[m.camera].sees(p)
            d = p - np.asarray(m.origin_m)
            true = (math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1])),
                    float(np.linalg.norm(d)))
            sd = np.sqrt(np.diag(m.covariance))
            sd[2] *= true[2] / m.range_m  # perception scales it with the measured range
            z.append((np.array([m.azimuth_rad, m.elevation_rad, m.range_m]) - true) / sd)
    z = np.array(z)
    assert np.all(np.abs(z.mean(axis=0)) < 0.15)
    assert np.all((z.std(axis=0) > 0.8) & (z.std(axis=0) < 1.2))
    assert 35 < false < 80  # 0.2 per frame and camera: 64 in 161 frames, less the too small


def test_sounds_carry_the_cone_angle_of_the_speaker() -> None:
    sc = scenario("unseen_speaker")
    errs = []
    for t, e in events("unseen_speaker"):
        if isinstance(e, SoundMeasurement) and e.voiced:
            origin, axis, fwd = microphone_pose(CFG, sc.angles(t))
            assert e.origin_m == origin and e.axis_m == axis and e.forward_m == fwd
            p = np.array([*sc.people[1].position_m(t), 0, 0, 0])
            errs.append(e.cone_angle_rad - cone_hx(p, origin, axis)[0])
            assert sc.people[1].speaks(t)
    assert len(errs) > 100 and abs(np.std(errs) - 0.05) < 0.01


@pytest.mark.parametrize("name,max_rmse", [("standing", 0.2), ("walking", 0.2),
                                           ("crossing", 0.2), ("out_and_back", 0.3),
                                           ("head_turns", 0.35), ("unseen_speaker", 0.35)])
def test_scenario_metrics_within_bounds(name: str, max_rmse: float) -> None:
    frames, _ = run(name)
    m = tracking_metrics(frames)
    assert m.id_switches == 0
    assert m.rmse_m < max_rmse
    assert m.mota > 0.9


def _track_of(name: str, person: str, t_s: float) -> int:
    """The confirmed track nearest to ``person`` at the sample nearest ``t_s``."""
    frames, _ = run(name)
    f = min(frames, key=lambda f: abs(f.t_s - t_s))
    truth = scenario(name).truth(f.t_s)[person]
    tid, pos = min(f.estimates.items(), key=lambda kv: math.dist(kv[1], truth))
    assert math.dist(pos, truth) < 0.5
    return tid


def test_crossing_keeps_identities() -> None:
    assert _track_of("crossing", "near", 1.0) == _track_of("crossing", "near", 8.5)
    assert _track_of("crossing", "far", 1.0) == _track_of("crossing", "far", 8.5)
    assert _track_of("crossing", "near", 1.0) != _track_of("crossing", "far", 1.0)


def test_walking_out_of_view_and_back_keeps_the_id() -> None:
    sc = scenario("out_and_back")
    walker = sc.people[0]
    t_away = 3.4
    view = next(e for t, e in events("out_and_back")
                if isinstance(e, FaceBatch) and t >= t_away).views[0]
    assert not view.sees(walker.position_m(t_away))
    assert _track_of("out_and_back", "walker", 0.8) == _track_of("out_and_back", "walker", 8.0)


def test_unseen_speaker_is_found_and_keeps_its_id() -> None:
    frames, belief = run("unseen_speaker")
    assert belief.counts["unseen_speakers"] >= 1 and belief.counts["takeovers"] == 1
    sc = scenario("unseen_speaker")
    speaker = sc.people[1]
    # re-run to look at the hypothesis before the head turns
    b = Belief(CFG.attention.belief)
    heard_id = None
    for t, e in events("unseen_speaker"):
        if isinstance(e, FaceBatch):
            b.update_faces(t, e.measurements, e.views)
        else:
            b.update_sound(e)
        if heard_id is None and t > 1.5:
            (h,) = [p for p in b.persons(t) if p.unseen_speaker]
            heard_id = h.track_id
            assert h.speaking
    p = b.person(heard_id, sc.duration_s)
    assert p is not None and not p.unseen_speaker
    assert math.dist(p.position_m, speaker.position_m(sc.duration_s)) < 0.3


def test_bench_report() -> None:
    result = bench_belief(CFG, people=(1, 20, 25), batches=20)
    assert set(result["people"]) == {"1", "20", "25"}
    assert all(r["confirmed"] == int(n) for n, r in result["people"].items())
    for r in result["people"].values():
        assert r["median_ms"] > 0 and r["p99_ms"] >= r["median_ms"] and r["median_cpu_ms"] > 0
    assert set(result["scenario_metrics"]) == {s.name for s in standard_scenarios()}
    assert all({"id_switches", "rmse_m", "mota"} <= set(m)
               for m in result["scenario_metrics"].values())
    text = lines(result)
    assert text[0].startswith("belief:") and any("crossing" in s for s in text)
    (slope,) = [s for s in text if "per extra person" in s]  # growth from 20 to 25 people
    assert slope.strip().startswith("20 -> 25 people:")
