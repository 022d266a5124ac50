"""cli/format: precision per unit and singular/plural in the human output."""

import math

from supsafe.cli import format as fmt


def test_counts_have_the_right_plural():
    assert fmt.count(1, "crash") == "1 crash"
    assert fmt.count(2, "crash") == "2 crashes"
    assert fmt.count(0, "crash") == "0 crashes"
    assert fmt.count(1, "lap") == "1 lap" and fmt.count(3, "lap") == "3 laps"
    assert fmt.count(1200, "step") == "1,200 steps"
    assert fmt.count(2, "intervention") == "2 interventions"


def test_numbers_read_as_their_unit():
    assert fmt.number(0.050000000000000003) == "0.05"
    assert fmt.number(10.000000) == "10"
    assert fmt.rate(10.0) == "10 Hz" and fmt.rate(9.87654) == "9.88 Hz"
    assert fmt.number(0.1 + 0.2) == "0.3"
    assert fmt.number(1234.5) == "1234" and fmt.number(-3.14159) == "-3.14"
    assert fmt.number(1.2345e-05) == "1.23e-05" and fmt.number(0.0) == "0" and fmt.number(17) == "17"
    assert fmt.number(None) == "n/a" and fmt.number(math.nan) == "n/a"
    assert fmt.metres(17.0) == "17.00 m" and fmt.metres(None) == "n/a"
    assert fmt.seconds(3.14159) == "3.14 s" and fmt.seconds(123.456) == "123.5 s" and fmt.seconds(4321.0) == "4321 s"
    assert fmt.seconds(None) == "n/a"
    assert fmt.percent(0.4567) == "45.7 %" and fmt.percent(1.0, 0) == "100 %"


def test_figures_of_any_type():
    assert fmt.figure(63162) == "63,162"
    assert fmt.figure(0.1234567) == "0.1235"
    assert fmt.figure(True) == "True" and fmt.figure("lab17") == "lab17" and fmt.figure(None) == "None"
    assert fmt.figure([1.0, 2.25]) == "[1, 2.25]"
    assert fmt.figure({"a": 0.30000000000000004}) == "{a: 0.3}"
