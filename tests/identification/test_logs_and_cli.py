"""Reading logs (HIL frames, bad input with exit 2) and the command line end to end."""

import sys

import numpy as np
import pytest

from softarm.identification.cli import main
from softarm.identification.logs import LogError, read_log


def _write(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def _good_rows(n=400, dt=0.025):
    t = np.arange(n) * dt
    return [(ti, 0.2 * np.sin(ti), 5e-4 * np.sin(ti)) for ti in t]


def test_hil_frames_count_once_at_arrival_time(tmp_path):
    rows = []
    for i in range(1000):  # 100 Hz loop, 40 Hz frames: 2 or 3 rows per frame
        t = i * 0.01
        frame = (i * 40) // 100
        age = t - frame / 40
        rows.append((t, 0.11, 0.1 * np.sin(frame / 40), 4e-4 * np.sin(t), frame, age))
    path = _write(tmp_path / "hil.csv", ["t", "q", "q_measured", "u", "frame_number", "frame_age"], rows)
    log = read_log(path)
    assert log.kind == "hil"
    assert len(log.meas_q) == 400  # 10 s of 40 Hz frames, not the 1000 loop rows
    assert np.allclose(log.meas_t, np.arange(400) / 40, atol=1e-9)
    assert np.allclose(log.meas_q, 0.1 * np.sin(np.arange(400) / 40))
    assert log.columns["angle"] == "q_measured"


@pytest.mark.parametrize("case, text", [
    ("missing", "no moment column"), ("order", "does not increase"), ("nan", "NaN or infinite"),
    ("short", "too short"), ("flat", "no excitation"), ("text", "is not a number")])
def test_bad_logs_exit_2_with_the_reason(tmp_path, capsys, case, text):
    rows = _good_rows()
    header = ["t", "q", "u"]
    if case == "missing":
        header, rows = ["t", "q", "v"], rows
    elif case == "order":
        rows[10] = (rows[9][0], *rows[10][1:])
    elif case == "nan":
        rows[20] = (rows[20][0], "nan", rows[20][2])
    elif case == "short":
        rows = rows[:30]
    elif case == "flat":
        rows = [(r[0], 0.0, 0.0) for r in rows]
    elif case == "text":
        rows[5] = (rows[5][0], "abc", rows[5][2])
    path = _write(tmp_path / "bad.csv", header, rows)
    with pytest.raises(LogError):
        read_log(path)
    assert main([str(path), "--out", str(tmp_path / "out"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert text in err and "bad.csv" in err
    assert not (tmp_path / "out").exists()


def test_custom_columns_and_bad_flags(tmp_path, capsys):
    rows = _good_rows()
    path = _write(tmp_path / "c.csv", ["time_s", "angle", "moment"], rows)
    log = read_log(path, time_column="time_s", angle_column="angle", moment_column="moment")
    assert len(log.meas_q) == len(rows)
    assert main([str(path), "--fix", "nope=1", "--time-column", "time_s", "--angle-column", "angle",
                 "--moment-column", "moment"]) == 2
    assert "--fix nope" in capsys.readouterr().err


def test_bad_cluster_flags_exit_2_before_fitting(tmp_path, capsys):
    path = _write(tmp_path / "log.csv", ["t", "q", "u"], _good_rows())
    assert main([str(path), "--workers", "0", "--out", str(tmp_path / "out")]) == 2
    assert "--workers must be >= 1" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit) as info:  # argparse: the two are exclusive
        main([str(path), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"])
    assert info.value.code == 2
