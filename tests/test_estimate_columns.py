"""``estimate_positions``, reading each joint's recent targets as one column, gives exactly
what the joint-by-joint code it replaced gave."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from gaze.controller import estimate_positions


def estimate_by_joint(readings, recent, tolerance):
    last = recent[-1]
    out = []
    for k, reading in enumerate(readings):
        lo = min(t[k] for t in recent)
        hi = max(t[k] for t in recent)
        out.append(last[k] if lo - tolerance <= reading <= hi + tolerance else reading)
    return out


value = st.one_of(st.floats(-2.0, 2.0), st.sampled_from([0.0, -0.0, float("nan")]))


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 6).flatmap(lambda n: st.tuples(
    st.lists(value, min_size=n, max_size=n),
    st.lists(st.tuples(*[value] * n), min_size=1, max_size=5))),
    st.sampled_from([0.0, 0.01, 0.05]))
def test_columns_give_the_joint_by_joint_estimate(case, tolerance: float) -> None:
    readings, recent = case
    got = estimate_positions(readings, recent, tolerance)
    want = estimate_by_joint(readings, recent, tolerance)
    assert [repr(v) for v in got] == [repr(v) for v in want]
