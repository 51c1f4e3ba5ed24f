"""fit_dataset's robust options: loss_scale="auto" (a first pass of plain fits, the scale
3σ̂ from their residuals), check_swaps and overlay_format, on the demo model and landmarks
(100 synthetic cat9 rows with 1 px noise)."""

import csv

import pytest

import cafm
from conftest import DEMO_LANDMARKS, DEMO_MODEL


def test_auto_loss_scale_matches_the_demo_noise(tmp_path):
    s = cafm.fit_dataset(str(DEMO_MODEL), DEMO_LANDMARKS, tmp_path / "out", outputs="params",
                         loss="cauchy", loss_scale="auto")
    scale = s["options"]["loss_scale"]
    # 1 px noise: the noise-matched scale is 3 px.
    assert abs(scale / 3.0 - 1.0) <= 0.25, s["noise_estimate"]
    assert s["noise_estimate"]["loss_scale"] == scale
    assert s["noise_estimate"]["rows"] >= 99
    assert s["robust_weights"]["points"] > 800
    with open(tmp_path / "out" / "params.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header[header.index("objective") + 1] == "loss_objective"


def test_a_fixed_scale_is_recorded_and_a_plain_run_has_none(tmp_path):
    s = cafm.fit_dataset(str(DEMO_MODEL), DEMO_LANDMARKS, tmp_path / "a", outputs="params",
                         loss="huber", loss_scale=5.0)
    assert s["options"]["loss"] == "huber" and s["options"]["loss_scale"] == 5.0
    assert "noise_estimate" not in s
    p = cafm.fit_dataset(str(DEMO_MODEL), DEMO_LANDMARKS, tmp_path / "b", outputs="params")
    for key in ("loss_scale", "loss"):
        assert key not in p["options"]
    assert "robust_weights" not in p and "swap_flags" not in p


def test_auto_loss_scale_errors(tmp_path):
    with open(DEMO_LANDMARKS) as f:
        header, row = f.readline(), f.readline()
    cells = row.rstrip("\n").split(",")
    cells[11:19] = [""] * 8
    tiny = tmp_path / "tiny.csv"
    tiny.write_text(header + ",".join(cells) + "\n")
    with pytest.raises(ValueError, match="fewer than the 20 needed"):
        cafm.fit_dataset(str(DEMO_MODEL), tiny, tmp_path / "out", loss="cauchy",
                         loss_scale="auto")
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match="auto"):
        cafm.fit_dataset(str(DEMO_MODEL), DEMO_LANDMARKS, tmp_path / "x", loss="cauchy",
                         loss_scale="big")


def test_check_swaps_and_overlay_format_options(tmp_path):
    s = cafm.fit_dataset(str(DEMO_MODEL), DEMO_LANDMARKS, tmp_path / "out", outputs="params",
                         check_swaps=True)
    # Clean synthetic rows: at most a stray flag among 100.
    assert s["swap_flags"] <= 1
    assert (tmp_path / "out" / "swaps.csv").exists()
    with pytest.raises(ValueError, match="overlay format"):
        cafm.fit_dataset(str(DEMO_MODEL), DEMO_LANDMARKS, tmp_path / "o",
                         overlay_format="gif")
