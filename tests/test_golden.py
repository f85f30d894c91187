"""The golden runs (tests/golden.py) give this CPU's recorded stats rows, bit for bit."""
import pytest

import golden

RECORDED = golden.rows_here()
CASES = {name: (sc, frames) for name, sc, frames in golden.cases()}


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden_rows_are_reproduced_bit_for_bit(name):
    if RECORDED is None:
        pytest.skip(f"no golden rows for this CPU ('{golden.machine()}'; the file has "
                    f"{sorted(golden.load())}): record them with python tests/golden.py")
    sc, frames = CASES[name]
    if name not in RECORDED and any(name in rows for rows in golden.load().values()):
        pytest.skip(f"{name}: recorded on other CPUs only (a physics change re-recorded it "
                    f"there): python tests/golden.py {name}")
    assert name in RECORDED, "case missing from tests/data/golden.json: python tests/golden.py --new"
    got = golden.run(sc, frames)
    want = RECORDED[name]
    assert len(got) == len(want), f"{name}: {len(got)} rows against {len(want)}"
    for k, (a, b) in enumerate(zip(got, want)):
        # the recorded keys (rows may have gained keys since)
        assert {key: a.get(key) for key in b} == b, f"{name}: frame {k + 1} differs"
