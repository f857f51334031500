"""CSV records (ffc.csvio): every error is one line naming the file, the line (as an editor numbers it) and the
column; no numpy text, no warnings."""

import warnings

import numpy as np
import pytest

from ffc.csvio import CSVError, read_table, write_columns


def test_round_trip_and_line_numbers(tmp_path):
    path = write_columns(tmp_path / "r.csv", ["time_s", "u"], [np.arange(3) * 1e-5, [0.0, 1.5e-6, -2e-6]])
    path.write_text("# comment: first\n" + path.read_text())   # a comment line moves the data down one line
    t = read_table(path, ["u"])
    assert t.header == ["time_s", "u"] and t.columns["u"].tolist() == [0.0, 1.5e-6, -2e-6]
    assert t.lines.tolist() == [3, 4, 5]   # line 1 the comment, line 2 the header


@pytest.mark.parametrize("text, expected", [
    ("a,b\n", "has a header (a, b) but no data rows"),
    ("", "is empty"),
    ("a,b\n1,2\n3\n", "line 3: 1 values; expected 2, one per header column (a, b)"),
    ("a,b\n1,2\n3,4,5\n", "line 3: 3 values; expected 2"),
    ("# x\na,b\n1,2\n3,oops\n", "line 4, column 'b': 'oops' is not a number"),
    ("a,a\n1,2\n", "must name every column once"),
])
def test_bad_files_are_one_clear_line(tmp_path, text, expected):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # numpy's "input contained no data" must not leak
        with pytest.raises(CSVError) as info:
            read_table(path)
    message = str(info.value)
    assert expected in message and "bad.csv" in message and "\n" not in message
    assert "usecols" not in message and "np." not in message


def test_missing_column_and_file(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(CSVError, match=r"has no column 'c'; it has \['a', 'b'\]"):
        read_table(path, ["c"])
    with pytest.raises(CSVError, match="cannot be read"):
        read_table(tmp_path / "nope.csv")
