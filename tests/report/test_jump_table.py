"""The table `twin jump` prints: columns named as jumps and speeds, speed after = speed before +
MuJoCo jump, the numbers those of the comparison."""

from __future__ import annotations

import pytest
from conftest import cached_run

from twin.analysis.compare import compare_jumps
from twin.report.summary import JUMP_COLUMNS, jump_table

HEADER = ["member", "speed before (rpm)", "analytic jump (rpm)", "MuJoCo jump (rpm)", "speed after (rpm)",
          "abs err (rpm)", "rel err"]


def _rows(text: str) -> dict[str, list[float]]:
    lines = text.splitlines()
    (i,) = [k for k, ln in enumerate(lines) if ln.strip().startswith("member")]
    out = {}
    for ln in lines[i + 1:]:
        cells = ln.split()
        if cells[0] == "max":
            break
        out[cells[0]] = [float(x) for x in cells[1:]]
    return out


@pytest.mark.parametrize("kind", ["friction_up", "ideal_down"])
def test_jump_table_columns_and_speed_after(kind):
    (j,) = compare_jumps(cached_run(kind))
    text = jump_table([j])
    assert list(JUMP_COLUMNS) == HEADER
    header = next(ln for ln in text.splitlines() if ln.strip().startswith("member"))
    positions = [header.index(name) for name in HEADER]
    assert positions == sorted(positions)             # every column named, in this order
    assert "speed after = speed before + MuJoCo jump" in text
    rows = _rows(text)
    assert set(rows) == set(j.analytic_rpm)
    for m, (before, analytic, mujoco, after, abs_err, rel_err) in rows.items():
        # printed to 4 decimals: each of the three is within 5e-5 of its value
        assert after == pytest.approx(before + mujoco, abs=1.5e-4)
        assert before == pytest.approx(j.v_minus_rpm[m], abs=5e-5)
        assert analytic == pytest.approx(j.analytic_rpm[m], abs=5e-5)
        assert mujoco == pytest.approx(j.mujoco_rpm[m], abs=5e-5)
        assert abs_err == pytest.approx(j.abs_error_rpm[m], rel=5e-3, abs=1e-300)
        assert rel_err == pytest.approx(j.rel_error[m], rel=5e-3, abs=1e-300)
    # the jump is a change, not a speed: the on-coming member comes to rest
    assert any(after == pytest.approx(0.0, abs=0.05) and abs(before) > 1.0 for before, _, _, after, *_ in rows.values())


def test_jump_table_without_shifts():
    assert jump_table([]) == "no shifts in this scenario"
