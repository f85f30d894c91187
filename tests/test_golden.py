"""The golden runs (tests/golden.py) give the recorded stats rows, bit for bit."""
import json

import pytest

import golden

RECORDED = json.load(open(golden.PATH))
CASES = {name: (sc, frames) for name, sc, frames in golden.cases()}


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden_rows_are_reproduced_bit_for_bit(name):
    sc, frames = CASES[name]
    assert name in RECORDED, "case missing from tests/data/golden.json: re-record it"
    got = golden.run(sc, frames)
    want = RECORDED[name]
    assert len(got) == len(want)
    for k, (a, b) in enumerate(zip(got, want)):
        # the recorded keys (rows may have gained keys since)
        assert {key: a.get(key) for key in b} == b, f"{name}: frame {k + 1} differs"
