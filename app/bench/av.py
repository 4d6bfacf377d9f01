"""``robotinho bench av``: the audio-visual attention benchmark. Does the robot look at the one
who speaks, in rooms with echoes and noise?

Scenes of 2-4 people, at bearings across the wide camera's view and outside it, some with
real photographs of faces (those scikit-image ships) and some drawn, speak in turns with
pauses and overlaps: espeak-ng's voices, the synthetic voice, and the real recording pysptk
ships where it is installed. Each scene runs closed loop (``app.sim.simulation``: rendered
cameras, the room's acoustics, the board emulator) in rooms of RT60 0.2-0.6 s at SNR 10-30 dB
(speech at 2 m over the room's noise). Per condition it reports the share of speech time
with the gaze on a speaker (each turn after its first 0.5 s), the time from a new speaker's
voice onset to the gaze, the turns away from a speaker in a camera's view (and, stricter,
every run off the speakers, late arrivals at one out of view included), how often the voice
is credited to the one who talks (frames with one speaker: the tracks heard in the last
0.3 s are theirs alone), and the unseen-speaker hypotheses started and how many were wrong
(started while every speaker was in a camera's view).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from app.sim.render import project_face
from app.sim.voices import SPEECH_RMS, VoiceError, arctic_path, speech_turns
from app.sim.world import World, WorldSpec
from attention.speaker_metrics import speaker_attention
from config import RobotConfig
from config.validate import build
from gaze.kinematics import camera_pose
from hardware.clock import stopwatch_s

RT60S_S = (0.2, 0.4, 0.6)
SNRS_DB = (10.0, 20.0, 30.0)
GOALS = {"share": 0.9, "latency_s": 0.5, "away_s": 0.3}
CREDIT_RECENT_S = 0.3  # a track credited with a voiced block this recently is heard now
SENSOR_NOISE_DB = -75.0  # the microphones' own noise, under every room's


@dataclass(frozen=True)
class Seat:
    """Where a person of a scene stands: bearing (rad, + left), distance, face height, and
    their face and voice."""

    azimuth_rad: float
    distance_m: float
    height_m: float
    face: str
    voice: str


SCENES: dict[str, tuple[Seat, ...]] = {
    "pair": (Seat(math.radians(16), 1.9, 1.55, "astronaut", "espeak"),
             Seat(math.radians(-20), 1.6, 1.45, "drawn", "synthetic")),
    "trio": (Seat(math.radians(24), 2.2, 1.6, "drawn", "espeak"),
                        Seat(math.radians(-8), 1.7, 1.5, "camera", "recorded"),
                        Seat(math.radians(-55), 1.4, 1.55, "drawn", "espeak")),
    "four": (Seat(math.radians(42), 1.5, 1.6, "drawn", "synthetic"),
             Seat(math.radians(12), 2.4, 1.55, "astronaut", "espeak"),
             Seat(math.radians(-14), 1.8, 1.5, "drawn", "espeak"),
             Seat(math.radians(-36), 2.0, 1.65, "camera", "recorded")),
}
NAMES = ("anna", "ben", "carla", "dave")


def turns_for(people: int, rng: np.random.Generator, count: int = 7, lead_s: float = 1.5
              ) -> list[tuple[int, float, float]]:
    """Turn-taking: ``count`` turns of 2-3.5 s, each by someone else than the last, with
    pauses of up to 0.7 s and overlaps of up to 0.4 s between them."""
    out = []
    t = lead_s
    who = int(rng.integers(people))
    for _ in range(count):
        length = float(rng.uniform(2.0, 3.5))
        out.append((who, t, t + length))
        t += length + float(rng.choice([rng.uniform(-0.4, -0.1), rng.uniform(0.2, 0.7)]))
        who = (who + int(rng.integers(1, people))) % people
    return out


def scene_world(name: str, rt60_s: float, snr_db: float, seed: int, recorded: str,
                turns: int = 7, camera_latency_s: float | None = None) -> WorldSpec:
    """The world of scene ``name`` (``turns`` turns) in a room of ``rt60_s`` with noise
    ``snr_db`` under speech at 2 m; ``recorded``: the voice standing for 'recorded' (a real
    recording, or espeak); ``camera_latency_s``: the cameras' (None: a world's default)."""
    seats = SCENES[name]
    rng = np.random.default_rng(seed)
    turns = turns_for(len(seats), rng, turns)
    people = []
    for i, seat in enumerate(seats):
        x = seat.distance_m * math.cos(seat.azimuth_rad)
        y = seat.distance_m * math.sin(seat.azimuth_rad)
        sway = 0.05 * float(rng.uniform(-1, 1))
        people.append({
            "name": NAMES[i], "face": seat.face,
            "voice": recorded if seat.voice == "recorded" else seat.voice,
            "voice_seed": int(seed * 10 + i), "skin": [int(v) for v in rng.integers(90, 220, 3)],
            "path": [[0.0, x, y, seat.height_m], [30.0, x + sway, y - sway, seat.height_m]],
            "speaking": [[s, e] for who, s, e in turns if who == i]})
    ambient_db = 20.0 * math.log10(SPEECH_RMS / 2.0) - snr_db
    spec = {"name": f"{name}, RT60 {rt60_s:g} s, SNR {snr_db:g} dB",
            "duration_s": round(max(e for _, _, e in turns) + 1.0, 2), "seed": seed,
            "noise_level_db": SENSOR_NOISE_DB,
            "room": {"width_m": 6.0, "depth_m": 5.0, "rt60_s": rt60_s,
                     "ambient_noise_db": round(ambient_db, 2)},
            "exhibits": [], "people": people}
    if camera_latency_s is not None:
        spec["camera_latency_s"] = camera_latency_s
    return build(WorldSpec, spec)


def _recorded_voice() -> str:
    """The real recording if pysptk ships it here, else espeak-ng in its place."""
    try:
        return str(arctic_path())
    except VoiceError:
        return "espeak"


def run_scene(cfg: RobotConfig, spec: WorldSpec, seed: int) -> dict:
    """One scene closed loop: the speaker figures and the unseen-speaker hypotheses."""
    from app.sim.simulation import Simulation

    cfg = replace(cfg, attention=replace(cfg.attention, arbiter=replace(
        cfg.attention.arbiter, explain_every_s=0.0)))
    world = World(spec)
    hypotheses: dict[int, bool] = {}  # track id -> wrong (every speaker then in view)
    credits: list[bool] = []  # per frame with one speaker: the voice credited to them alone
    sim: Simulation | None = None

    def on_frames(t_s: float, _results, _decision) -> None:
        assert sim is not None
        persons = sim.pipeline.persons(t_s)
        for p in persons:
            if p.unseen_speaker and p.track_id not in hypotheses:
                hypotheses[p.track_id] = _all_speakers_in_view(sim, t_s)
        truth = sim.world.people_at(t_s)
        talking = [q for q in truth if q.speaking]
        if len(talking) == 1:
            heard = {_nearest(truth, p.position_m) for p in persons
                     if t_s - p.last_voice_s <= CREDIT_RECENT_S}
            credits.append(heard == {talking[0].name})

    sim = Simulation(cfg, world, seed, on_frames=on_frames)
    sim.run()
    turns = speech_turns(spec, spec.duration_s, repeat=False, audio=sim.audio)
    sa = speaker_attention(sim.log.focus, turns, spec.duration_s, view_log=sim.log.in_view)
    return {"scene": spec.name, "share": sa.share, "speech_s": sa.speech_s,
            "latencies_s": list(sa.latencies_s), "away_s": list(sa.away_s),
            "away_visible_s": list(sa.away_visible_s),
            "hypotheses": len(hypotheses), "wrong_hypotheses": sum(hypotheses.values()),
            "credit_accuracy": float(np.mean(credits)) if credits else math.nan,
            "id_switches": sim.log.tracking.result().id_switches}


def _nearest(truth, position_m) -> str | None:
    """The true person nearest ``position_m`` (None if nobody is within 1 m)."""
    best = min(truth, key=lambda q: math.dist(q.position_m, position_m), default=None)
    return best.name if best is not None and math.dist(best.position_m, position_m) <= 1.0 \
        else None


def _all_speakers_in_view(sim, t_s: float) -> bool:
    """Whether every person speaking at ``t_s`` is inside some camera's image now (an
    unseen-speaker hypothesis then was wrong); True also when nobody speaks."""
    angles = sim.pipeline.history.at(t_s)
    for person in sim.world.people_at(t_s):
        if not person.speaking:
            continue
        seen = any(project_face(sim.models[c.name], camera_pose(sim.cfg.kinematics, c, angles),
                                person.position_m, person.face_width_m) is not None
                   for c in sim.cfg.cameras)
        if not seen:
            return False
    return True


def bench_av(cfg: RobotConfig, seed: int = 0, quick: bool = False,
             scenes: tuple[str, ...] | None = None,
             camera_latency_s: float | None = None) -> dict:
    """Every scene in every room (``quick``: the pair in two rooms), the cameras' faces
    ``camera_latency_s`` late (None: a world's default); figures per condition."""
    recorded = _recorded_voice()
    names = scenes or (("pair",) if quick else tuple(SCENES))
    conditions = [(0.4, 20.0), (0.6, 10.0)] if quick else [
        (rt, snr) for rt in RT60S_S for snr in SNRS_DB]
    t0 = stopwatch_s()
    rows = []
    latency = math.nan
    for rt60, snr in conditions:
        runs = []
        for k, name in enumerate(names):
            spec = scene_world(name, rt60, snr, seed + k, recorded,
                               camera_latency_s=camera_latency_s)
            latency = spec.camera_latency_s
            runs.append(run_scene(cfg, spec, seed + k))
        rows.append(_condition(rt60, snr, runs))
    return {"seed": seed, "recorded_voice": recorded, "scenes": list(names),
            "camera_latency_s": latency,
            "conditions": rows, "overall": _overall(rows), "goals": GOALS,
            "seconds": stopwatch_s() - t0}


def _condition(rt60: float, snr: float, runs: list[dict]) -> dict:
    speech = sum(r["speech_s"] for r in runs)
    share = sum(r["share"] * r["speech_s"] for r in runs if math.isfinite(r["share"]))
    lat = [x for r in runs for x in r["latencies_s"]]
    away = [x for r in runs for x in r["away_s"]]
    seen = [x for r in runs for x in r["away_visible_s"]]
    return {"rt60_s": rt60, "snr_db": snr, "share": share / speech if speech else math.nan,
            "latency_median_s": float(np.median(lat)) if lat else math.nan,
            "latencies_s": lat, "never_reached": sum(1 for x in lat if math.isinf(x)),
            "turns_away_over_0.3s": sum(1 for a in away if a > GOALS["away_s"]),
            "longest_away_s": max(away, default=0.0),
            "turns_away_from_visible_over_0.3s": sum(1 for a in seen if a > GOALS["away_s"]),
            "longest_away_from_visible_s": max(seen, default=0.0),
            "credit_accuracy": float(np.nanmean([r["credit_accuracy"] for r in runs])),
            "hypotheses": sum(r["hypotheses"] for r in runs),
            "wrong_hypotheses": sum(r["wrong_hypotheses"] for r in runs),
            "id_switches": sum(r["id_switches"] for r in runs), "runs": runs}


def _overall(rows: list[dict]) -> dict:
    met = [r["share"] >= GOALS["share"] and r["latency_median_s"] <= GOALS["latency_s"]
           and r["turns_away_from_visible_over_0.3s"] == 0 for r in rows]
    return {"conditions_meeting_goal": sum(met), "conditions": len(rows),
            "worst_share": min(r["share"] for r in rows),
            "worst_latency_median_s": max(r["latency_median_s"] for r in rows)}


def lines(result: dict) -> list[str]:
    """The benchmark as a table, one row per room."""
    out = [f"scenes: {', '.join(result['scenes'])}; recorded voice: {result['recorded_voice']}; "
           f"camera latency {1000 * result['camera_latency_s']:g} ms",
           f"{'RT60 s':>6} {'SNR dB':>6} {'on speaker':>10} {'onset->gaze':>11} "
           f"{'away>0.3s':>9} {'longest':>7} {'off>0.3s':>8} {'longest':>7} {'who talks':>9} "
           f"{'unseen (wrong)':>14} {'id sw':>5}"]
    for r in result["conditions"]:
        out.append(f"{r['rt60_s']:6.1f} {r['snr_db']:6.0f} {r['share']:10.3f} "
                   f"{r['latency_median_s']:9.2f} s {r['turns_away_from_visible_over_0.3s']:9d} "
                   f"{r['longest_away_from_visible_s']:5.2f} s {r['turns_away_over_0.3s']:8d} "
                   f"{r['longest_away_s']:5.2f} s {r['credit_accuracy']:9.3f} "
                   f"{r['hypotheses']:9d} ({r['wrong_hypotheses']}){r['id_switches']:9d}")
    o, g = result["overall"], result["goals"]
    out.append("away: the gaze off a speaker in a camera's view; off: off every speaker, the "
               "late arrivals at one out of view included (their onset->gaze time)")
    out.append(f"goal: on speaker >= {g['share']:g}, onset->gaze median <= {g['latency_s']:g} s,"
               f" no turn away from a visible speaker > {g['away_s']:g} s; met in "
               f"{o['conditions_meeting_goal']} of {o['conditions']} rooms "
               f"({result['seconds']:.0f} s)")
    return out
