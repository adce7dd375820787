"""`sdp-drake compare`: the side-by-side table against hand-computed means and stds."""

import json

import pytest

from sdp_drake.cli import main
from sdp_drake.comparison import comparison_markdown, group_rates


def _results(rates: dict[str, tuple[bool, list[float]]], seeds=(100, 101), episodes=4) -> dict:
    return {"config": {"seeds": list(seeds), "episodes": episodes},
            "tasks": {t: {"long_horizon": lh, "success_rate": {"per_seed": {str(s): r for s, r in zip(seeds, per)}}}
                      for t, (lh, per) in rates.items()}}


A = _results({"pick": (False, [1.0, 0.5]), "push": (False, [0.5, 0.5]), "two_in_bin": (True, [0.0, 0.5])})
B = _results({"pick": (False, [0.25, 0.25]), "push": (False, [0.0, 0.5]), "two_in_bin": (True, [0.0, 0.0])})


def test_group_rates_average_tasks_per_seed():
    assert group_rates(A, False) == {"100": 0.75, "101": 0.5}
    assert group_rates(A, True) == {"100": 0.0, "101": 0.5}
    assert group_rates(A, None) == pytest.approx({"100": 0.5, "101": 0.5})


def test_table_rows_and_columns(tmp_path, capsys):
    text = comparison_markdown({"sdp": A, "dp": B})
    lines = text.splitlines()
    assert "| Task | sdp | dp |" in lines
    # sample std over the two seeds: pick (1.0, 0.5) -> 75.0 ± 0.25 * sqrt(2) = 35.4
    assert "| pick | 75.0 ± 35.4 | 25.0 ± 0.0 |" in lines
    assert "| two_in_bin (long-horizon) | 25.0 ± 35.4 | 0.0 ± 0.0 |" in lines
    # per seed, single-step tasks: sdp (0.75, 0.5), dp (0.125, 0.375)
    assert "| **single-step average** | **62.5 ± 17.7** | **25.0 ± 17.7** |" in lines
    assert "8 per task" in lines[0]
    for name, res in (("sdp", A), ("dp", B)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(res))
    assert main(["compare", str(tmp_path / "sdp"), str(tmp_path / "dp"), "--out", str(tmp_path / "t.md")]) == 0
    assert (tmp_path / "t.md").read_text().strip() == text.strip()
    assert main(["compare", str(tmp_path / "nothing")]) == 2


def test_different_protocols_are_refused():
    with pytest.raises(ValueError, match="not comparable"):
        comparison_markdown({"a": A, "b": _results({"pick": (False, [1.0])}, seeds=(100,))})
