"""sitl.campaign.plots: the three figures are written and are PNGs."""

from __future__ import annotations

from sitl.campaign import report
from sitl.campaign.plots import write_campaign_plots
from campaign_harness import synthetic


def test_three_figures(tmp_path):
    cols = synthetic()
    sens = report.sensitivity(cols, ["c1", "c2"], ["a", "b"])
    names = write_campaign_plots(tmp_path, cols, ["c1", "c2"], sens, {"c1": "One"})
    assert names == ["rms_by_controller.png", "pass_fail.png", "sensitivity.png"]
    for n in names:
        data = (tmp_path / n).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
