"""The training-speed benchmark runs end to end on a tiny environment and refuses bad sizes."""

from __future__ import annotations

import pytest

from rl_locomotion_policy.bench_env import main, run


def test_a_tiny_benchmark_measures_every_rate_and_prints_the_ratios(capsys: pytest.CaptureFixture[str]) -> None:
    result = run(num_envs=4, steps=2, threads=1, physics_dt=0.002, raw_seconds=0.05, replan=True)
    assert result.substeps == 5
    for rate in (result.raw_before, result.raw_after, result.rollout, result.env, result.env_steps):
        assert rate > 0.0
    assert result.env == pytest.approx(result.env_steps * 5)
    table = result.table()
    assert f"{result.env / result.raw:.2f}" in table and "env / rollout alone" in table


@pytest.mark.parametrize("argv", [["--num-envs", "0"], ["--raw-seconds", "0"], ["--physics-dt", "-0.001"]])
def test_bad_sizes_are_refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "must be" in capsys.readouterr().err
