"""Reference trajectories (docs/model.md section 5)."""

import math

import numpy as np
import pytest

from softarm.control import ReferenceSample
from softarm.references import (CsvReference, CsvReferenceError, SineReference, StepReference,
                                make_reference)


def test_default_sine_is_eq_37():
    # Eq. (37), docs/model.md section 5: qr = 0.5 sin t, dqr = 0.5 cos t, ddqr = -0.5 sin t.
    reference = SineReference()
    for t in (0.0, 0.7, 3.0, 19.99):
        assert reference.sample(t) == pytest.approx(
            (0.5 * math.sin(t), 0.5 * math.cos(t), -0.5 * math.sin(t)), rel=1e-15, abs=1e-16)
    assert isinstance(reference.sample(1.0), ReferenceSample)


def test_sine_derivatives_are_consistent():
    # Central differences of q and dq (h = 1e-5, truncation ~1e-10) equal dq and ddq.
    reference, h = SineReference(amplitude=0.3, frequency=2.5), 1e-5
    for t in (0.1, 1.3, 4.0):
        ahead, behind = reference.sample(t + h), reference.sample(t - h)
        now = reference.sample(t)
        assert (ahead.q - behind.q) / (2 * h) == pytest.approx(now.dq, rel=1e-8)
        assert (ahead.dq - behind.dq) / (2 * h) == pytest.approx(now.ddq, rel=1e-8)


def test_step():
    reference = StepReference(amplitude=0.4, start_time=1.0)
    assert reference.sample(0.999) == (0.0, 0.0, 0.0)
    assert reference.sample(1.0) == (0.4, 0.0, 0.0)
    assert reference.sample(50.0) == (0.4, 0.0, 0.0)
    assert StepReference().sample(0.0) == (0.5, 0.0, 0.0)  # documented default: 0.5 rad at t = 0


def _write(path, text):
    path.write_text(text)
    return path


def test_csv_with_all_columns_interpolates_linearly(tmp_path):
    # Expected: linear interpolation between rows, first row before the start, last q with
    # zero derivatives after the end (documented in CsvReference).
    path = _write(tmp_path / "ref.csv", "t,q,dq,ddq,comment\n0,0,1,0,a\n1,1,1,-2,b\n3,2,0.5,0,c\n")
    reference = CsvReference(path)
    assert reference.derived == ()
    assert reference.sample(0.5) == pytest.approx((0.5, 1.0, -1.0))
    assert reference.sample(2.0) == pytest.approx((1.5, 0.75, -1.0))
    assert reference.sample(-1.0) == (0.0, 1.0, 0.0)
    assert reference.sample(3.0) == reference.sample(10.0) == (2.0, 0.0, 0.0)
    assert reference.duration == 3.0


def test_csv_derivatives_computed_when_absent(tmp_path):
    # q = 0.5 sin t on a non-uniform grid (h ~ 1-2 ms): numpy.gradient is second order, so
    # dq and ddq match 0.5 cos t and -0.5 sin t to ~h^2 (1e-5 allowed; 1e-4 for ddq at the
    # ends where one-sided differences of a differentiated signal lose accuracy).
    rng = np.random.default_rng(1)
    t = np.cumsum(np.r_[0.0, rng.uniform(1e-3, 2e-3, 3000)])
    lines = ["t,q"] + [f"{float(v)!r},{0.5 * math.sin(v)!r}" for v in t]
    reference = CsvReference(_write(tmp_path / "ref.csv", "\n".join(lines) + "\n"))
    assert reference.derived == ("dq", "ddq")
    for s in np.linspace(0.01, t[-1] - 0.01, 50):
        sample = reference.sample(s)
        assert sample.q == pytest.approx(0.5 * math.sin(s), abs=1e-6)
        assert sample.dq == pytest.approx(0.5 * math.cos(s), abs=1e-5)
        assert sample.ddq == pytest.approx(-0.5 * math.sin(s), abs=1e-4)


def test_csv_with_dq_only_derives_ddq(tmp_path):
    path = _write(tmp_path / "ref.csv", "q,t,dq\n0,0,0\n0.5,1,1\n2,2,2\n")
    reference = CsvReference(path)
    assert reference.derived == ("ddq",)
    # numpy.gradient of dq = t on the uniform grid is exactly 1 (second order is exact).
    assert reference.sample(1.5).ddq == pytest.approx(1.0)


@pytest.mark.parametrize("text, problems", [
    ("time,q\n0,1\n1,2\n", ["line 1: missing column(s) ['t']"]),
    ("t,angle\n0,1\n", ["missing column(s) ['q']"]),
    ("", ["empty file"]),
    ("t,q\n0,0\n0.5,1\n0.5,2\n0.2,3\n",
     ["line 4: t = 0.5 does not increase (line 3: 0.5)", "line 5: t = 0.2 does not increase"]),
    ("t,q\n0,0\n1,nan\n2,x\n3,\n4,inf\n",
     ["line 3: q = 'nan' is not finite", "line 4: q = 'x' is not a number",
      "line 5: q = '' is not a number", "line 6: q = 'inf' is not finite"]),
    ("t,q\n0,0\n", ["1 data row(s): at least 2 are needed"]),
])
def test_malformed_csv_lists_every_problem(tmp_path, text, problems):
    path = _write(tmp_path / "bad.csv", text)
    with pytest.raises(CsvReferenceError) as info:
        CsvReference(path)
    for problem in problems:
        assert any(problem in found for found in info.value.messages), info.value.messages
    assert str(path) in str(info.value)


def test_many_problems_are_all_kept_but_the_message_stays_short(tmp_path):
    path = _write(tmp_path / "bad.csv", "t,q\n" + "".join(f"{k},x\n" for k in range(30)))
    with pytest.raises(CsvReferenceError) as info:
        CsvReference(path)
    assert len(info.value.problems) == 30
    assert str(info.value).endswith("- ... and 20 more") and str(info.value).count("\n") == 11  # 10 shown


def test_missing_csv(tmp_path):
    with pytest.raises(FileNotFoundError, match="reference CSV not found"):
        CsvReference(tmp_path / "absent.csv")


def test_make_reference(tmp_path):
    assert isinstance(make_reference("sine"), SineReference)
    step = make_reference("step", amplitude=0.2, start_time=0.5)
    assert step.sample(0.6) == (0.2, 0.0, 0.0)
    path = _write(tmp_path / "ref.csv", "t,q\n0,0\n1,1\n")
    assert make_reference("csv", path=path).sample(0.5).q == pytest.approx(0.5)
    with pytest.raises(ValueError, match="unknown reference 'ramp'; valid: chirp, csv, cycles, multisine, sine, staircase, step"):
        make_reference("ramp")
    with pytest.raises(ValueError, match=r"takes \['amplitude', 'frequency'\], not \['period'\]"):
        make_reference("sine", period=2.0)
    for bad in (dict(frequency=0.0), dict(frequency=-1.0), dict(amplitude=float("nan"))):
        with pytest.raises(ValueError):
            SineReference(**bad)
    with pytest.raises(ValueError, match="start_time must be finite"):
        StepReference(start_time=float("inf"))
