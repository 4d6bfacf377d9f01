"""The human comparison (issue 16): references, measurement of a simulated gaze shift, the fit,
the bundled human-like profile, and the paper's claims for both profiles."""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from app.cli.main import main
from config import RobotConfig, load_config
from gaze import human, human_fit, human_refs
from gaze.chain import ChainParams, chain_params
from gaze.experiments import compare_experiment, step_experiment
from gaze.stability import check_config
from tests import test_experiments as paper

PROFILE = "profiles/human_like.yaml"


@pytest.fixture(scope="module")
def human_cfg() -> RobotConfig:
    with resources.as_file(resources.files("config").joinpath(PROFILE)) as path:
        return load_config(path)


@pytest.fixture(scope="module", params=["paper", "human_like"])
def profile(request, cfg: RobotConfig, human_cfg: RobotConfig) -> tuple[RobotConfig, ChainParams]:
    c = cfg if request.param == "paper" else human_cfg
    return c, chain_params(c, "yaw")


# --- references -------------------------------------------------------------------------------


def test_every_relation_cites_known_sources_and_states_its_range() -> None:
    keys = [r.key for r in human_refs.RELATIONS]
    assert len(keys) == len(set(keys))
    for r in human_refs.RELATIONS:
        assert r.sources and all(s in human_refs.SOURCES for s in r.sources), r.key
        assert r.published
        if r.found:
            assert r.low is not None and r.high is not None and r.low <= r.high, r.key
        else:  # what the literature we read does not give is not filled in
            assert r.low is None and r.high is None and r.published.startswith("not found")
    for s in human_refs.SOURCES.values():
        assert s.url.startswith("http") and s.citation


def test_docs_give_every_relation_and_source() -> None:
    text = (Path(__file__).parent.parent / "docs" / "human_gaze.md").read_text(encoding="utf-8")
    for r in human_refs.RELATIONS:
        assert f"`{r.key}`" in text, r.key
    for s in human_refs.SOURCES.values():
        assert s.url in text, s.key


# --- measuring a gaze shift -------------------------------------------------------------------


def test_shifts_from_a_posture_start_where_the_fig4_experiment_does(yaw: ChainParams) -> None:
    r = step_experiment(yaw, from_rad=-40 * human.DEG, to_rad=20 * human.DEG)
    before = r.trajectory.start_rad
    assert human.settled_posture(yaw, -40 * human.DEG) == pytest.approx(before)
    m = human.measure_shift(yaw, human.ShiftSpec(-40.0, 60.0))
    assert m.positions_deg[0] == pytest.approx(before / human.DEG)
    assert human.settled_posture(yaw, 0.0) == pytest.approx(np.zeros(3))


def test_small_shift_first_step_and_no_head(yaw: ChainParams) -> None:
    m = human.measure_shift(yaw, human.ShiftSpec(0.0, 5.0))
    # Eq. 5 from the centre: the eye's first step is eta * theta, well below its speed limit
    assert m.eye_peak_velocity_deg_s == pytest.approx(yaw.gains[0] * 5.0 / yaw.period_s)
    assert m.onset_ms["eye"] == 0.0
    assert m.onset_ms["neck"] is None and m.onset_ms["spine"] is None
    assert m.head_onset_ms is None and m.head_duration_ms is None
    assert m.order == "eye"
    assert 0 < m.eye_amplitude_deg < 5.0 and m.eye_duration_ms is not None


def test_large_shift_moves_all_joints_in_the_same_period(yaw: ChainParams) -> None:
    m = human.measure_shift(yaw, human.ShiftSpec(0.0, 60.0))
    assert m.order == "eye=neck=spine"  # Eq. 5 starts every joint on the same error
    assert m.lag_ms("neck") == 0.0 and m.lag_ms("spine") == 0.0 and m.head_onset_ms == 0.0
    assert m.eye_amplitude_deg < yaw.limits_rad[0] / human.DEG + 1e-9
    assert m.head_amplitude_deg == pytest.approx(m.neck_amplitude_deg + m.spine_amplitude_deg)
    assert m.eye_peak_velocity_deg_s <= yaw.max_step_rad[0] / yaw.period_s / human.DEG + 1e-6
    assert m.positions_deg.shape == (1 + int(round(human.WINDOW_S / yaw.period_s)), 3)


def test_negative_shift_mirrors_positive(yaw: ChainParams) -> None:
    a = human.measure_shift(yaw, human.ShiftSpec(0.0, 40.0))
    b = human.measure_shift(yaw, human.ShiftSpec(0.0, -40.0))
    assert b.eye_amplitude_deg == pytest.approx(a.eye_amplitude_deg)
    assert b.head_peak_velocity_deg_s == pytest.approx(a.head_peak_velocity_deg_s)


def test_deviation_judges_the_range() -> None:
    r = human_refs.RELATIONS[0]
    inside = human.Deviation(r, (r.low + r.high) / 2, True)
    below = human.Deviation(r, r.low - 50.0, False)
    assert human.cost([inside]) == 0.0
    assert human.cost([below]) == pytest.approx(50.0 / r.high)


def test_deviations_of_the_paper_profile(yaw: ChainParams) -> None:
    devs = {d.relation.key: d for d in human.deviations(human.measure_all(yaw))}
    assert set(devs) == {r.key for r in human_refs.RELATIONS}
    for d in devs.values():
        assert (d.inside is None) == (not d.relation.found or d.robot is None)
    # the gaps the docs explain: onsets in the same period, the eye limited by its 0.5 rad
    assert devs["eye_first_fraction"].robot == 0.0
    assert devs["eye_amplitude_max"].robot < 0.5 / human.DEG
    assert devs["gaze_gain_at_eye_end"].inside is False


# --- the profile, the fit, the paper's claims ---------------------------------------------------


def test_bundled_profile_is_within_the_servos_and_stable(human_cfg: RobotConfig) -> None:
    check_config(human_cfg)
    for joint in ("eye", "neck", "spine"):
        j = next(j for j in human_cfg.gaze.yaw.joints if j.name == joint)
        assert j.max_speed_rad_s <= human_fit.servo_top_speed(human_cfg, joint) + 1e-12


def test_human_like_profile_is_nearer_the_human_relations(
        cfg: RobotConfig, human_cfg: RobotConfig) -> None:
    paper_cost = human.cost(human.deviations(human.measure_all(chain_params(cfg, "yaw"))))
    fitted = human.deviations(human.measure_all(chain_params(human_cfg, "yaw")))
    assert human.cost(fitted) < paper_cost


def test_paper_claims_hold_for_both_profiles(profile) -> None:
    c, p = profile
    claims = human_fit.paper_claims(p, c.gaze.eta)
    assert all(claims.values()), claims
    # and the checks of tests/test_experiments.py themselves, on this profile's chain
    paper.test_step_eye_first_then_neck_then_spine(p)
    paper.test_frequency_fast_targets_are_followed_by_the_eyes(p)
    paper.test_amplitude_uncomfortable_eyes_recruit_neck_and_spine(p)
    compare = compare_experiment(p, c.gaze.eta)
    paper.test_compare_runs_the_paper_protocol(p, compare)
    paper.test_compare_more_joints_less_tracking_error(compare)
    paper.test_compare_more_joints_less_discomfort(compare, p)
    paper.test_compare_simple_strategy_costs_more(compare)


def test_fit_on_a_small_grid_writes_a_loadable_profile(cfg: RobotConfig, tmp_path: Path) -> None:
    grid = {"a": (0.1,), "eta": (0.05, 0.1), "inertia_exponent": (0.4,),
            "eye_fraction": (0.5,), "neck_fraction": (1.0,)}
    r = human_fit.fit(cfg, grid=grid, check_claims=2)
    assert r.tried == 2 and r.stable == 2 and all(r.claims.values())
    assert r.best.eye_speed_rad_s == pytest.approx(5.0)
    path = tmp_path / "p.yaml"
    path.write_text(human_fit.profile_yaml(r.best, r.best_cost, 9.0), encoding="utf-8")
    loaded = load_config(path)
    assert loaded.gaze.eta == r.best.eta
    assert chain_params(loaded, "yaw").max_step_rad[0] == pytest.approx(5.0 * 0.012)


def test_experiment_human_cli(tmp_path: Path, capsys) -> None:
    assert main(["experiment", "human", "--json", "--out", str(tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["inside_count"]) == {"paper", "human_like"}
    assert len(data["relations"]) == len(human_refs.RELATIONS)
    for r in data["relations"]:
        assert set(r["robot"]) == {"paper", "human_like"}
    assert all(all(c.values()) for c in data["paper_claims"].values())
    for name in ("human_main_sequence", "human_head_contribution", "human_onsets"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    rows = (tmp_path / "human_shifts.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * len(human.default_shifts())
    assert json.loads((tmp_path / "human_deviations.json").read_text()) == data
    assert not math.isnan(data["cost"]["paper"])


def test_fit_and_world_flags_are_for_the_human_experiment_only(tmp_path: Path, capsys) -> None:
    assert main(["experiment", "step", "--fit", "--out", str(tmp_path)]) == 2
    assert "--fit" in capsys.readouterr().err
    assert main(["experiment", "compare", "--world", "5", "--out", str(tmp_path)]) == 2
    assert "--world" in capsys.readouterr().err
