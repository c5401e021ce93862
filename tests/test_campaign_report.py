"""sitl.campaign.report: summary per controller, Spearman sensitivity ranking, Markdown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.campaign import report
from sitl.campaign.spec import spec_from_dict
from campaign_harness import synthetic


def test_summary_per_controller():
    cols = synthetic()
    s1, s2 = report.summarize(cols, ["c1", "c2"])
    e1 = cols["rms_w"][:30]
    assert s1["flights"] == 30 and s1["pass_rate"] == 1.0 and s1["diverged"] == 0
    assert math.isclose(s1["median"], float(np.median(e1))) and math.isclose(s1["worst"], float(e1.max()))
    assert math.isclose(s1["p95"], float(np.percentile(e1, 95)))
    assert s2["diverged"] == 1 and math.isinf(s2["worst"]) and s2["reasons"]["diverged"] == 1
    assert s2["pass_rate"] == float(np.mean(cols["passed"][30:]))
    text = report.text_table([s1, s2], {"c1": "One"})
    assert text.splitlines()[1].startswith("One") and "diverged" in text.splitlines()[2]


def test_sensitivity_ranks_the_input_that_matters_first():
    cols = synthetic()
    sens = report.sensitivity(cols, ["c1", "c2"], ["a", "b"])
    assert math.isclose(sens["c1"]["a"], 1.0) and abs(sens["c1"]["b"]) < 0.5
    assert sens["c2"]["a"] > 0.9  # the diverged flight counts as the largest error
    assert [k for k, _ in report.ranking(sens)] == ["a", "b"]


def test_markdown_has_the_table_ranking_and_plots():
    spec = spec_from_dict({"cases": 30, "duration": 12.0, "criteria": {"rms_max": 0.2},
                           "inputs": {"m0_ratio": {"dist": "uniform", "low": 0.9, "high": 1.1}}})
    cols = synthetic()
    summary = report.summarize(cols, ["c1", "c2"])
    sens = report.sensitivity(cols, ["c1", "c2"], ["a", "b"])
    md = report.summary_markdown(spec, summary, sens, {"c1": "One"}, {"cases": 30, "flown": 60, "skipped": 0, "elapsed": 1.0},
                         ["x.png"])
    assert "| One | 30 | 100.0% |" in md and "rms_w <= 0.2 m" in md and "| `a` | " in md and "![x.png](x.png)" in md
    assert "diverged 1" in md


def test_per_axis_percentiles_rates_and_paired_wins():
    import numpy as np

    n = 4
    cols = {"controller": np.array(["a"] * n + ["b"] * n, dtype=object),
            "case_key": np.array([f"k{i}" for i in range(n)] * 2, dtype=object)}
    for j, ax in enumerate(("rms_w_x", "rms_w_y", "rms_w_z")):
        a = np.array([0.1, 0.2, 0.3, 0.4]) * (j + 1)
        b = a * np.array([0.5, 2.0, 0.5, 0.5])  # b better on 3 of the 4 cases
        cols[ax] = np.concatenate([a, b])
    cols["rms_w_z"][-1] = np.nan  # b diverged on the last case: a loss
    cols["thrust_rate_rms_w"] = np.array([1.0] * n + [2.0] * n)
    cols["torque_rate_rms_w"] = np.array([3.0] * n + [4.0] * n)
    rows = report.per_axis(cols, ["a", "b"])
    assert rows[0]["rms_w_x"] == (pytest.approx(0.25), pytest.approx(np.percentile([0.1, 0.2, 0.3, 0.4], 95)))
    assert rows[1]["wins_rms_w_x"] == 0.75 and rows[1]["wins_rms_w_z"] == 0.5 and np.isnan(rows[0]["wins_rms_w_x"])
    assert rows[1]["rms_w_z"][1] == np.inf and rows[1]["torque_rate_rms_w"] == 4.0
    text = "\n".join(report.axis_table(rows, {"a": "A"}))
    assert "better than A on x / y / z" in text and "| b |" in text and "75% / 75% / 50%" in text
