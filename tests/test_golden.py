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
    where = RECORDED.get("_machine")
    hint = ("" if where == golden.machine() else f" (recorded on '{where}', this CPU is "
            f"'{golden.machine()}': re-record with python tests/golden.py)")
    assert len(got) == len(want), f"{name}: {len(got)} rows against {len(want)}{hint}"
    for k, (a, b) in enumerate(zip(got, want)):
        # the recorded keys (rows may have gained keys since)
        assert {key: a.get(key) for key in b} == b, f"{name}: frame {k + 1} differs{hint}"
