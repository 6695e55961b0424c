"""Tests of cstsim.io.logs: reading PLC logs of conveyor starts."""

import math

import numpy as np
import pandas as pd
import pytest

from cstsim.errors import ParameterError
from cstsim.io.logs import (
    SIGNALS,
    ColumnSpec,
    Log,
    LogFormatError,
    LogMap,
    load_map,
    map_from_options,
    read_log,
)

RPM = 2 * math.pi / 60
N_NOMINAL = 1490 * RPM

MAP_TOML = """
[log]
time = { column = "t", unit = "s" }
input_power = { column = "P_in", unit = "kW" }
motor_speed = { column = "n_motor", nominal = "1490 rpm" }
output_speed = { column = "n_out", unit = "rpm" }
clutch_pressure = { column = "p", unit = "bar" }
oil_temperature = { column = "T_oil", unit = "degC" }
"""


def start_frame(n=51, dt=0.1):
    """A plausible start in file units: kW, normalised motor speed, rpm, bar, degC."""
    t = np.round(np.arange(n) * dt, 6)
    x = t / t[-1]
    return pd.DataFrame(
        {
            "t": t,
            "P_in": 50 + 700 * x,
            "n_motor": 0.2 + 0.78 * x,
            "n_out": 30 * x**2,
            "p": 2 + 40 * x,
            "T_oil": 40 + 2 * x,
        }
    )


def write_csv(path, frame, sep=",", decimal=".", header_lines=()):
    text = frame.to_csv(sep=sep, decimal=decimal, index=False)
    path.write_text("".join(f"{line}\n" for line in header_lines) + text)
    return path


def lines_csv(path, *lines):
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def log_map(tmp_path):
    path = tmp_path / "map.toml"
    path.write_text(MAP_TOML)
    return load_map(path)


def simple_map(**limits):
    """A map for the small hand-written CSVs: columns t, P, n, w, p, all in SI."""
    return LogMap(
        time=ColumnSpec("t"),
        signals={
            "input_power": ColumnSpec("P"),
            "motor_speed": ColumnSpec("n"),
            "output_speed": ColumnSpec("w"),
            "clutch_pressure": ColumnSpec("p"),
        },
        source="test map",
        **limits,
    )


def small_csv(path, rows, header="t,P,n,w,p"):
    """CSV with one line per row; ``rows`` are tuples or strings."""
    body = [r if isinstance(r, str) else ",".join(str(c) for c in r) for r in rows]
    return lines_csv(path, header, *body)


def ramp_rows(n=11, dt=1.0):
    return [(i * dt, 1000 + 100 * i, 10 + i, 0.5 * i, 1e5 + 1e4 * i) for i in range(n)]


def expect_error(path, log_map, *fragments):
    with pytest.raises(LogFormatError) as info:
        read_log(path, log_map)
    text = str(info.value)
    for fragment in fragments:
        assert fragment in text, text
    return info.value


# ---------------------------------------------------------------------------
# clean files


def check_start(log: Log, frame: pd.DataFrame):
    data = log.data
    assert list(data.columns) == ["time", *SIGNALS]
    assert (data.dtypes == np.float64).all()
    np.testing.assert_allclose(data["time"], frame["t"])
    np.testing.assert_allclose(data["input_power"], frame["P_in"] * 1e3)
    np.testing.assert_allclose(data["motor_speed"], frame["n_motor"] * N_NOMINAL)
    np.testing.assert_allclose(data["output_speed"], frame["n_out"] * RPM)
    np.testing.assert_allclose(data["clutch_pressure"], frame["p"] * 1e5)
    np.testing.assert_allclose(data["oil_temperature"], frame["T_oil"])
    assert log.sample_interval == pytest.approx(0.1)
    assert log.repairs == []
    assert log.gaps == []


def test_clean_csv_with_units_and_normalised_column(tmp_path, log_map):
    frame = start_frame()
    path = write_csv(tmp_path / "start.csv", frame, header_lines=["# conveyor 3, start 12"])
    log = read_log(path, log_map)
    check_start(log, frame)
    assert log.notes == []
    assert log.source == str(path)


def test_parquet_round_trip(tmp_path, log_map):
    frame = start_frame()
    path = tmp_path / "start.parquet"
    frame.to_parquet(path, index=False)
    check_start(read_log(path, log_map), frame)


def test_parquet_with_datetime_column(tmp_path, log_map):
    frame = start_frame(n=5)
    frame["t"] = pd.Timestamp("2024-03-01 10:00:00") + pd.to_timedelta(frame["t"], unit="s")
    path = tmp_path / "start.parquet"
    frame.to_parquet(path, index=False)
    log = read_log(path, log_map)
    np.testing.assert_allclose(log.data["time"], [0, 0.1, 0.2, 0.3, 0.4])
    assert any("timestamps" in note for note in log.notes)


def test_tab_separated(tmp_path, log_map):
    frame = start_frame(n=6)
    log = read_log(write_csv(tmp_path / "tab.txt", frame, sep="\t"), log_map)
    np.testing.assert_allclose(log.data["clutch_pressure"], frame["p"] * 1e5)


def test_decimal_comma_semicolon(tmp_path, log_map):
    frame = start_frame(n=11)
    path = write_csv(tmp_path / "eu.csv", frame, sep=";", decimal=",")
    assert "0,1;" in path.read_text()
    log = read_log(path, log_map)
    np.testing.assert_allclose(log.data["time"], frame["t"])
    np.testing.assert_allclose(log.data["input_power"], frame["P_in"] * 1e3)
    assert any("decimal commas" in note for note in log.notes)


def test_decimal_point_in_decimal_comma_file_is_an_error(tmp_path):
    path = lines_csv(
        tmp_path / "eu.csv", "t;P;n;w;p", "0,0;1;2,5;1;3", "1,0;1.234;2,6;2;4", "2,0;2;2,7;3;5"
    )
    expect_error(path, simple_map(), "column 'P' (input_power), line 3", "'1.234'", "thousands")


def test_decimal_comma_in_comma_file_gets_a_hint(tmp_path):
    path = lines_csv(tmp_path / "x.csv", "t,P,n,w,p", '0,1,"2,5",1,3', "1,2,3,2,4")
    expect_error(path, simple_map(), "line 2", "'2,5'", "decimal commas are read only")


def test_iso_timestamps(tmp_path):
    rows = [
        ("2024-03-01T10:15:00.000+01:00", 1, 10, 0, 1e5),
        ("2024-03-01T10:15:00.250+01:00", 2, 11, 1, 2e5),
        ("2024-03-01T09:15:01Z", 3, 12, 2, 3e5),
        ("2024-03-01T10:15:01.500+01:00", 4, 13, 3, 4e5),
    ]
    log = read_log(small_csv(tmp_path / "iso.csv", rows), simple_map())
    np.testing.assert_allclose(log.data["time"], [0, 0.25, 1.0, 1.5])
    assert any("from the first row (2024-03-01T09:15:00+00:00)" in n for n in log.notes)


def test_iso_timestamps_with_a_bad_cell(tmp_path):
    rows = [("2024-03-01 10:15:00", 1, 10, 0, 1), ("yesterday", 2, 11, 1, 2)]
    expect_error(small_csv(tmp_path / "iso.csv", rows), simple_map(), "line 3", "'yesterday'")


@pytest.mark.parametrize(
    "stamp", ["01.03.2024 06:00:{:02d}", "3/1/2024 06:00:{:02d}", "06:00:{:02d}"]
)
def test_other_date_formats_give_one_clear_error(tmp_path, stamp):
    # day-first (German) and month-first dates, and bare clock times: one message about the
    # time format, not one "cannot read as a number" per cell (with a decimal-comma hint in
    # a ';' file)
    rows = [f"{stamp.format(i)};{1 + i};{10 + i};{i};{1e5 * (i + 1):g}" for i in range(5)]
    path = lines_csv(tmp_path / "de.csv", "t;P;n;w;p", *rows)
    err = expect_error(path, simple_map(), "line 2", "ISO 8601", stamp.format(0))
    assert len(err.problems) == 1, err.problems
    assert "decimal" not in str(err) and "as a number" not in str(err)


def test_time_in_minutes_and_offset(tmp_path):
    rows = [(0.0, 1, 10, 0, 1), (0.5, 2, 11, 1, 2), (1.0, 3, 12, 2, 3)]
    path = small_csv(tmp_path / "min.csv", rows)
    log_map = simple_map()
    log_map.time = ColumnSpec("t", unit="min")
    log_map.signals["clutch_pressure"] = ColumnSpec("p", unit="bar", offset=-5e4)
    log = read_log(path, log_map)
    np.testing.assert_allclose(log.data["time"], [0, 30, 60])
    np.testing.assert_allclose(log.data["clutch_pressure"], [5e4, 15e4, 25e4])


def test_percent_normalised_column(tmp_path):
    rows = [(0, 1, 50, 0, 1), (1, 2, 100, 1, 2)]
    log_map = simple_map()
    log_map.signals["motor_speed"] = ColumnSpec("n", unit="%", nominal=N_NOMINAL)
    log = read_log(small_csv(tmp_path / "pct.csv", rows), log_map)
    np.testing.assert_allclose(log.data["motor_speed"], [N_NOMINAL / 2, N_NOMINAL])


# ---------------------------------------------------------------------------
# file structure


def test_empty_file(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("")
    expect_error(path, simple_map(), f"{path}: the file is empty")
    path.write_text("# only a comment\n\n")
    expect_error(path, simple_map(), "the file is empty")


def test_header_without_rows(tmp_path):
    path = lines_csv(tmp_path / "head.csv", "# export", "t,P,n,w,p")
    expect_error(path, simple_map(), f"{path}: the file has a header (line 2) but no data")


def test_parquet_without_rows(tmp_path, log_map):
    path = tmp_path / "empty.parquet"
    start_frame().iloc[:0].to_parquet(path, index=False)
    expect_error(path, log_map, "columns but no data rows")


def test_missing_file(tmp_path):
    expect_error(tmp_path / "nope.csv", simple_map(), "nope.csv: no such file")
    # without a map, too: the missing file is named, not the missing map
    expect_error(tmp_path / "nope.csv", None, "nope.csv: no such file")


def test_map_next_to_the_log_or_as_a_file(tmp_path):
    path = small_csv(tmp_path / "plc.csv", ramp_rows(5))
    with pytest.raises(LogFormatError) as info:
        read_log(path)
    # the Python API's words, not the command line's
    assert "pass log_map" in str(info.value) and "plc.map.toml" in str(info.value)
    assert "--map" not in str(info.value)
    (tmp_path / "plc.map.toml").write_text(
        '[log]\ntime = "t"\ninput_power = "P"\nmotor_speed = "n"\noutput_speed = "w"\n'
        'clutch_pressure = "p"\n'
    )
    expected = read_log(path, simple_map()).data
    pd.testing.assert_frame_equal(read_log(path).data, expected)
    pd.testing.assert_frame_equal(read_log(path, tmp_path / "plc.map.toml").data, expected)
    pd.testing.assert_frame_equal(read_log(path, str(tmp_path / "plc.map.toml")).data, expected)
    with pytest.raises(TypeError, match="log_map must be"):
        read_log(path, 42)


def test_missing_columns_and_bad_units_reported_together(tmp_path):
    path = small_csv(tmp_path / "cols.csv", ramp_rows(3), header="time,P,n_mot,w,p")
    log_map = simple_map()
    log_map.signals["motor_speed"] = ColumnSpec("n_motor")
    log_map.signals["output_speed"] = ColumnSpec("w", unit="bar")
    err = expect_error(
        path,
        log_map,
        "no column 't' for time",
        "no column 'n_motor' for motor_speed (did you mean 'n_mot'?)",
        "the file's columns are: 'time', 'P', 'n_mot', 'w', 'p'",
        "output_speed (column 'w'): expected a rotational speed",
    )
    assert isinstance(err, ParameterError)
    assert len(err.problems) == 4
    assert all(p.startswith(str(path)) or p.startswith("test map") for p in err.problems)


def test_header_that_looks_like_data(tmp_path):
    path = lines_csv(tmp_path / "nohead.csv", "0,1,2,3,4", "1,2,3,4,5")
    expect_error(path, simple_map(), "needs a header row")


def test_unit_row_below_header(tmp_path):
    rows = ["s,W,rad/s,rad/s,Pa", *(",".join(map(str, r)) for r in ramp_rows(3))]
    path = small_csv(tmp_path / "units.csv", rows)
    expect_error(path, simple_map(), "line 2 holds no numbers: a unit row")


def test_cut_off_last_line_is_dropped(tmp_path):
    rows = [*ramp_rows(4), "4.0,1400,14"]
    log = read_log(small_csv(tmp_path / "cut.csv", rows), simple_map())
    assert len(log.data) == 4
    assert log.repairs == [
        "dropped the incomplete last line 6 (3 of 5 fields): the log was probably cut off "
        "while being written"
    ]


def test_short_line_inside_is_an_error(tmp_path):
    rows = ramp_rows(4)
    rows[1] = "1.0,1100"
    expect_error(small_csv(tmp_path / "short.csv", rows), simple_map(), "line 3 has 2 fields")


# ---------------------------------------------------------------------------
# units in the map


@pytest.mark.parametrize(
    ("unit", "fragment"),
    [
        ("bar", "expected a rotational speed (rad/s)"),
        ("rpmm", "unknown unit 'rpmm'"),
        ("1/min", "ambiguous unit '1/min' for a rotational speed"),
        ("Hz", "ambiguous unit 'Hz' for a rotational speed"),
    ],
)
def test_bad_speed_unit(tmp_path, unit, fragment):
    log_map = simple_map()
    log_map.signals["motor_speed"] = ColumnSpec("n", unit=unit)
    path = small_csv(tmp_path / "u.csv", ramp_rows(3))
    expect_error(path, log_map, "test map: motor_speed (column 'n')", fragment)


# ---------------------------------------------------------------------------
# cells


def test_non_numeric_cell(tmp_path):
    rows = ramp_rows(5)
    rows[2] = "2.0,1200,OVERFLOW,1.0,120000"
    expect_error(
        small_csv(tmp_path / "txt.csv", rows),
        simple_map(),
        "column 'n' (motor_speed), line 4: cannot read 'OVERFLOW' as a number",
    )


def test_infinite_cell_is_an_error(tmp_path):
    rows = ramp_rows(5)
    rows[2] = "2.0,1200,inf,1.0,120000"
    expect_error(small_csv(tmp_path / "inf.csv", rows), simple_map(), "line 4", "'inf'")


@pytest.mark.parametrize("marker", ["", "NaN", "nan", "-", "NA"])
def test_nan_markers_are_missing_values(tmp_path, marker):
    rows = ramp_rows(5)
    rows[2] = f"2.0,1200,{marker},1.0,120000"
    log = read_log(small_csv(tmp_path / "nan.csv", rows), simple_map())
    assert log.data["motor_speed"][2] == pytest.approx(12.0)
    assert log.repairs == [
        "signal motor_speed (column 'n'): 1 missing value(s) in 1 run(s) interpolated "
        "linearly: t = 2 s"
    ]


def test_missing_time_is_an_error(tmp_path):
    rows = ramp_rows(4)
    rows[1] = ",1100,11,0.5,110000"
    expect_error(small_csv(tmp_path / "t.csv", rows), simple_map(), "time (column 't') is missing")


# ---------------------------------------------------------------------------
# time axis


def test_duplicate_times_keep_first(tmp_path):
    rows = ramp_rows(5)
    rows.insert(3, (2.0, 9999, 12, 1.0, 120000))  # same time as row 2, other power
    rows.insert(3, (2.0, 1200, 12, 1.0, 120000))  # an exact copy
    log = read_log(small_csv(tmp_path / "dup.csv", rows), simple_map())
    np.testing.assert_allclose(log.data["time"], [0, 1, 2, 3, 4])
    assert log.data["input_power"][2] == 1200
    assert log.repairs == [
        "dropped 2 row(s) repeating the time of the row before (the first row of each time is "
        "kept): t = 2 s (line 5), t = 2 s (line 6); 1 of them had other values than the kept row"
    ]


def test_time_going_backwards(tmp_path):
    rows = ramp_rows(5)
    rows[3] = (1.5, 1300, 13, 1.5, 130000)
    expect_error(
        small_csv(tmp_path / "back.csv", rows),
        simple_map(),
        "time goes backwards: t = 1.5 s at line 5 follows t = 2 s at line 4",
    )


def test_irregular_sampling_is_noted(tmp_path):
    times = [0, 0.1, 0.25, 0.3, 0.4, 0.5]
    rows = [(t, 1000 + i, 10 + i, i, 1e5 + i) for i, t in enumerate(times)]
    log = read_log(small_csv(tmp_path / "irr.csv", rows), simple_map())
    assert log.repairs == []
    assert log.notes == [
        "irregular sampling: interval min 0.05 s, median 0.1 s, max 0.15 s "
        "(2 of 5 intervals differ from the median by more than 1%)"
    ]


def test_gap_is_kept_and_reported(tmp_path):
    times = [*range(0, 6), *range(17, 23)]
    rows = [(t, 1000 + t, 10 + t, t, 1e5 + t) for t in times]
    log = read_log(small_csv(tmp_path / "gap.csv", rows), simple_map())
    assert len(log.data) == len(times)
    assert log.gaps == [(5.0, 17.0)]
    assert log.repairs == [
        "gap of 12 s at t = 5 s (next sample at t = 17 s, max_gap 5 s): values are "
        "interpolated linearly across it"
    ]


def test_max_gap_from_map(tmp_path):
    rows = [(t, 1000 + t, 10 + t, t, 1e5 + t) for t in (0, 1, 2, 4, 5, 6)]
    log = read_log(small_csv(tmp_path / "gap.csv", rows), simple_map(max_gap=1.5))
    assert log.gaps == [(2.0, 4.0)]


# ---------------------------------------------------------------------------
# NaN runs


def with_nan(rows, column, indices):
    out = [list(r) for r in rows]
    for i in indices:
        out[i][column] = "NaN"
    return out


def test_long_nan_run_is_an_error(tmp_path):
    rows = with_nan(ramp_rows(30), 4, range(5, 20))  # pressure missing for 16 s
    expect_error(
        small_csv(tmp_path / "long.csv", rows),
        simple_map(),
        "signal clutch_pressure (column 'p'): 15 missing value(s) (t = 5-19 s) leave 16 s "
        "without data, more than max_nan_run = 10 s",
    )


def test_nan_run_limit_from_map(tmp_path):
    rows = with_nan(ramp_rows(12), 2, [4, 5])
    path = small_csv(tmp_path / "nan.csv", rows)
    log = read_log(path, simple_map(max_nan_run=3.0))
    np.testing.assert_allclose(log.data["motor_speed"][3:7], [13, 14, 15, 16])
    expect_error(path, simple_map(max_nan_run=2.5), "leave 3 s without data")


def test_short_nan_at_start_is_held(tmp_path):
    rows = with_nan(ramp_rows(12), 1, [0, 1])
    log = read_log(small_csv(tmp_path / "lead.csv", rows), simple_map())
    np.testing.assert_allclose(log.data["input_power"][:3], [1200, 1200, 1200])
    assert log.repairs == [
        "signal input_power (column 'P'): 2 missing value(s) at the start of the log "
        "(t = 0-1 s) held at the first value 1200"
    ]


def test_short_nan_at_end_is_held(tmp_path):
    rows = with_nan(ramp_rows(12), 3, [11])
    log = read_log(small_csv(tmp_path / "trail.csv", rows), simple_map())
    assert log.data["output_speed"].iloc[-1] == 5.0
    assert "at the end of the log (t = 11 s) held at the last value 5" in log.repairs[0]


def test_long_nan_at_start_is_an_error(tmp_path):
    rows = with_nan(ramp_rows(20), 1, range(0, 12))
    expect_error(
        small_csv(tmp_path / "lead.csv", rows),
        simple_map(),
        "at the start of the log (t = 0-11 s) leave 12 s without data",
        "cannot extrapolate",
    )


def test_signal_without_values(tmp_path):
    rows = with_nan(ramp_rows(5), 3, range(5))
    expect_error(
        small_csv(tmp_path / "none.csv", rows),
        simple_map(),
        "signal output_speed (column 'w') has no values",
    )


# ---------------------------------------------------------------------------
# plausibility


def test_constant_required_signal(tmp_path, log_map):
    # an exactly constant signal may be an ideal source or a logged setpoint: the reader
    # notes it and leaves the verdict to the replay (which finds engagements or not)
    frame = start_frame(n=10)
    frame["n_out"] = 0.0
    frame["p"] = 42.0
    log = read_log(write_csv(tmp_path / "const.csv", frame), log_map)
    assert log.constant == {
        "output_speed": "signal output_speed (column 'n_out') is constant at 0 rpm",
        "clutch_pressure": "signal clutch_pressure (column 'p') is constant at 42 bar",
    }
    assert set(log.constant.values()) <= set(log.notes)


def test_constant_optional_signal_is_a_note(tmp_path, log_map):
    frame = start_frame(n=10)
    frame["T_oil"] = 40.0
    log = read_log(write_csv(tmp_path / "const.csv", frame), log_map)
    assert log.notes == ["signal oil_temperature (column 'T_oil') is constant at 40 degC"]


def test_negative_motor_speed_is_an_error(tmp_path):
    rows = ramp_rows(11)
    rows[1] = (1.0, 1100, -1.0, 0.5, 110000)  # max 20 rad/s: -5 % is -1 rad/s; -1.0 is fine
    rows[2] = (2.0, 1200, -1.5, 1.0, 120000)
    expect_error(
        small_csv(tmp_path / "neg.csv", rows),
        simple_map(),
        "signal motor_speed (column 'n') goes down to -1.5 rad/s at t = 2 s, below -5% of its "
        "maximum (20 rad/s)",
    )


def test_negative_output_speed_is_an_error(tmp_path):
    # a sign glitch in the output speed: w goes from 0.5 i rad/s (max 5) to -1.5 for two
    # samples; -5 % of the maximum is -0.25 rad/s
    rows = ramp_rows(11)
    rows[4] = (4.0, 1400, 14, -1.5, 140000)
    rows[5] = (5.0, 1500, 15, -1.5, 150000)
    expect_error(
        small_csv(tmp_path / "neg.csv", rows),
        simple_map(),
        "signal output_speed (column 'w') goes down to -1.5 rad/s at t = 4 s, below -5% of its "
        "maximum (5 rad/s): a sign error",
    )
    # noise at rest: within 5 % of the maximum, kept with a note
    rows[4], rows[5] = (4.0, 1400, 14, -0.2, 140000), (5.0, 1500, 15, 2.5, 150000)
    log = read_log(small_csv(tmp_path / "noise.csv", rows), simple_map())
    assert log.data["output_speed"][4] == -0.2
    assert any("output_speed (column 'w') has small negative values" in n for n in log.notes)


def test_small_negative_pressure_is_kept(tmp_path):
    rows = ramp_rows(11)
    rows[0] = (0.0, 1000, 10, 0.0, -5000)  # max 2e5 Pa: -2.5 %
    log = read_log(small_csv(tmp_path / "neg.csv", rows), simple_map())
    assert log.data["clutch_pressure"][0] == -5000
    assert log.notes == [
        "signal clutch_pressure (column 'p') has small negative values down to -5000 Pa "
        "(sensor offset or noise): kept as they are"
    ]


def test_negative_pressure_in_file_units(tmp_path, log_map):
    frame = start_frame(n=10)
    frame.loc[0, "p"] = -10.0
    expect_error(write_csv(tmp_path / "neg.csv", frame), log_map, "goes down to -10 bar")


# ---------------------------------------------------------------------------
# maps


def test_load_map_values(tmp_path):
    path = tmp_path / "map.toml"
    path.write_text(MAP_TOML + '\n[repair]\nmax_gap = "2 s"\nmax_nan_run = "500 ms"\n')
    log_map = load_map(path)
    assert log_map.source == str(path)
    assert log_map.time == ColumnSpec("t", "s")
    assert log_map.signals["motor_speed"].nominal == pytest.approx(N_NOMINAL)
    assert log_map.signals["input_power"] == ColumnSpec("P_in", "kW")
    assert (log_map.max_gap, log_map.max_nan_run) == (2.0, pytest.approx(0.5))


def test_load_map_from_mapping_with_plain_names():
    doc = {
        "log": {
            "time": "t",
            "input_power": "P",
            "motor_speed": "n",
            "output_speed": "w",
            "clutch_pressure": {"column": "p", "offset": "-0.1 bar"},
        }
    }
    log_map = load_map(doc)
    assert log_map.source == "mapping"
    assert log_map.signals["output_speed"] == ColumnSpec("w")
    assert log_map.signals["clutch_pressure"].offset == pytest.approx(-1e4)
    assert "oil_temperature" not in log_map.signals


def test_load_map_errors_all_at_once(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(
        "[log]\n"
        'time = "t"\n'
        'input_power = { column = "P", unit = "bar" }\n'
        'motor_sped = "n"\n'
        'output_speed = { column = "w", unti = "rpm" }\n'
        'clutch_pressure = { column = "p", nominal = "69 rpm" }\n'
        "[repairs]\n"
    )
    with pytest.raises(LogFormatError) as info:
        load_map(path)
    problems = info.value.problems
    text = "\n".join(problems)
    assert "unknown table [repairs] (did you mean 'repair'?)" in text
    assert "[log] motor_sped: unknown signal (did you mean 'motor_speed'?)" in text
    assert "missing required signal 'motor_speed'" in text
    assert "unknown key 'unti' (did you mean 'unit'?)" in text
    assert "clutch_pressure: nominal: expected a pressure (Pa)" in text
    assert "input_power (column 'P'): expected a power (W)" in text
    # a signal whose entry is broken is not reported as missing as well
    assert "missing required signal 'output_speed'" not in text
    assert len(problems) == 6
    assert all(p.startswith(str(path)) for p in problems)


def test_load_map_missing_time_and_bad_repair(tmp_path):
    doc = {
        "log": {s: s for s in ("input_power", "motor_speed", "output_speed", "clutch_pressure")},
        "repair": {"max_gap": "3 bar", "max_nan_run": -1},
    }
    with pytest.raises(LogFormatError) as info:
        load_map(doc)
    text = str(info.value)
    assert "mapping: time: the time column is required" in text
    assert "max_gap: expected a time (s)" in text
    assert "max_nan_run must be a positive time in s, got -1" in text


def test_load_map_invalid_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[log\n")
    with pytest.raises(LogFormatError, match="not valid TOML"):
        load_map(path)


def test_map_from_options():
    log_map = map_from_options(
        time="Zeit:ms",
        input_power="P_in:kW",
        motor_speed="n:nominal=1490 rpm",
        output_speed="n_out : %: nominal=100 rpm",
        clutch_pressure="p:bar:offset=-0.2 bar",
        oil_temperature="T",
        max_gap="2 s",
    )
    assert log_map.source == "options"
    assert log_map.time == ColumnSpec("Zeit", "ms")
    assert log_map.signals["input_power"] == ColumnSpec("P_in", "kW")
    assert log_map.signals["motor_speed"].nominal == pytest.approx(N_NOMINAL)
    assert log_map.signals["output_speed"] == ColumnSpec("n_out", "%", pytest.approx(100 * RPM))
    assert log_map.signals["clutch_pressure"].offset == pytest.approx(-2e4)
    assert log_map.signals["oil_temperature"] == ColumnSpec("T")
    assert (log_map.max_gap, log_map.max_nan_run) == (2.0, None)


def test_map_from_options_errors():
    with pytest.raises(LogFormatError) as info:
        map_from_options(
            time="t",
            input_power="P:rpm",
            motor_speed="n:nominl=1490 rpm",
            clutch_pressure="p:bar:bar",
        )
    text = str(info.value)
    assert "options: input_power (column 'P'): expected a power (W)" in text
    assert "unknown item 'nominl' (did you mean 'nominal'?)" in text
    assert "options: missing required signal 'output_speed'" in text
    assert "clutch_pressure='p:bar:bar': unit given twice" in text
    assert len(info.value.problems) == 4


def test_map_from_options_reads_a_log(tmp_path):
    frame = start_frame(n=8)
    path = write_csv(tmp_path / "opt.csv", frame, sep=";", decimal=",")
    log_map = map_from_options(
        time="t",
        input_power="P_in:kW",
        motor_speed="n_motor:nominal=1490 rpm",
        output_speed="n_out:rpm",
        clutch_pressure="p:bar",
    )
    log = read_log(path, log_map)
    assert list(log.data.columns) == ["time", *SIGNALS][:-1]
    np.testing.assert_allclose(log.data["motor_speed"], frame["n_motor"] * N_NOMINAL)


def test_column_mapped_twice():
    log_map = simple_map()
    log_map.signals["output_speed"] = ColumnSpec("n")
    with pytest.raises(LogFormatError, match="column 'n' is mapped to both motor_speed and"):
        read_log("unused.csv", log_map)


def test_temperature_offset_is_a_difference(tmp_path):
    rows = [(0, 1, 10, 0, 1, 40), (1, 2, 11, 1, 2, 41)]
    path = small_csv(tmp_path / "temp.csv", rows, header="t,P,n,w,p,T [°F]")
    doc = {
        "log": {
            "time": "t",
            "input_power": "P",
            "motor_speed": "n",
            "output_speed": "w",
            "clutch_pressure": " p ",
            "oil_temperature": {"column": "T [°F]", "unit": "degF", "offset": "2 K"},
        }
    }
    log = read_log(path, load_map(doc))
    np.testing.assert_allclose(
        log.data["oil_temperature"], [(40 - 32) / 1.8 + 2, (41 - 32) / 1.8 + 2]
    )


def test_windows_encoding_is_noted(tmp_path):
    path = tmp_path / "win.csv"
    path.write_bytes("t;P;n;w;p;T [°C]\n0;1;10;0;1;5\n1;2;11;1;2;6\n".encode("cp1252"))
    log = read_log(path, simple_map())
    assert log.notes == [f"{path} is not valid UTF-8: read as Windows-1252"]
    np.testing.assert_allclose(log.data["input_power"], [1, 2])


def test_normalised_values_are_shown_with_si(tmp_path, log_map):
    frame = start_frame(n=10)
    frame.loc[3, "n_motor"] = -0.5
    expect_error(
        write_csv(tmp_path / "neg.csv", frame),
        log_map,
        f"goes down to -0.5 (= {-0.5 * N_NOMINAL:.6g} rad/s) at t = 0.3 s",
    )


# ---------------------------------------------------------------------------
# a plain numeric CSV is read at once (pandas' C parser), with the same outcome


def _outcome(path, log_map):
    """Everything read_log gives for ``path``: the table's bits and what it reported, or
    the error and its problems."""
    try:
        log = read_log(path, log_map)
    except LogFormatError as exc:
        return ("error", exc.problems)
    data = {c: log.data[c].to_numpy().tobytes() for c in log.data.columns}
    return ("log", data, log.repairs, log.notes, log.gaps, log.constant, log.sample_interval)


PLAIN_VARIANTS = {
    # name: (edit of the rows of ramp_rows(40) as strings, read at once?)
    "plain": (lambda rows: None, True),
    "markers": (lambda rows: rows[5].__setitem__(2, "N/A") or rows[7].__setitem__(3, ""), True),
    "signed-zero": (lambda rows: rows[6].__setitem__(3, "-0"), True),
    "tiny-and-spaced": (lambda rows: rows[8].__setitem__(4, " 1e-320 "), True),
    "repeated-time": (lambda rows: rows[9].__setitem__(0, rows[8][0]), True),
    "time-backwards": (lambda rows: rows.insert(12, ["3.5", "1", "1", "1", "1"]), True),
    "missing-time": (lambda rows: rows[14].__setitem__(0, ""), True),
    "beyond-plausibility": (lambda rows: rows[3].__setitem__(1, "1e13"), False),
    "infinite": (lambda rows: rows[3].__setitem__(1, "-inf"), False),
    "word": (lambda rows: rows[3].__setitem__(2, "high"), False),
    "quoted": (lambda rows: rows[3].__setitem__(2, '"12"'), False),
    "comment-inside": (lambda rows: rows.insert(10, ["# operator note"]), False),
    "blank-line": (lambda rows: rows.insert(10, [""]), False),
    "short-last-line": (lambda rows: rows.append(["40"]), False),
}


@pytest.mark.parametrize("sep", [",", ";", "\t"])
@pytest.mark.parametrize("variant", list(PLAIN_VARIANTS))
def test_a_plain_csv_reads_the_same_at_once_and_cell_by_cell(tmp_path, monkeypatch, sep, variant):
    import cstsim.io.logs as logs

    edit, at_once = PLAIN_VARIANTS[variant]
    rows = [[str(c) for c in r] for r in ramp_rows(40)]
    edit(rows)
    # a comment and a blank line before the header, CRLF line ends, a text column and a
    # cell in Windows-1252 the map does not use
    lines = ["# exported by the PLC", "", sep.join(["t", "P", "n", "w", "p", "state"])]
    lines += [sep.join([*r, "läuft" if len(r) == 5 else ""]) for r in rows]
    path = tmp_path / "log.csv"
    path.write_bytes(("\r\n".join(lines) + "\r\n").encode("cp1252"))
    taken = []
    plain = logs._plain_numeric_csv

    def spy(*args):
        table = plain(*args)
        taken.append(table is not None)
        return table

    monkeypatch.setattr(logs, "_plain_numeric_csv", spy)
    fast = _outcome(path, simple_map())
    monkeypatch.setattr(logs, "NUMERIC_FAST_PATH", False)
    slow = _outcome(path, simple_map())
    assert taken == [at_once]
    assert fast == slow
    if variant == "time-backwards":  # the places are the file's lines either way
        assert "at line 16 follows" in str(fast)
