"""sitl.campaign.report: summary per controller, Spearman sensitivity ranking, Markdown."""

from __future__ import annotations

import math

import numpy as np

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
