"""The training record's curves come from the run's TensorBoard events."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from rl_locomotion_policy.train_report import main, read_scalars, update_share


@pytest.mark.slow
def test_curves_and_update_share_from_a_smoke_run(smoke_run: Path, tmp_path: Path) -> None:
    scalars = read_scalars(smoke_run)
    assert [step for step, _ in scalars["Perf/total_fps"]] == [0, 1]
    assert 0.0 < update_share(scalars) < 1.0
    assert main([str(smoke_run), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "curves.png").stat().st_size > 10_000
    rows = list(csv.reader(open(tmp_path / "curves.csv", encoding="utf-8")))
    assert rows[0][0] == "iteration" and len(rows) == 3


def test_missing_events_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path)]) == 2
    assert "no TensorBoard event file" in capsys.readouterr().err
