"""`pgexplore reproduce`: figures, data, verdicts and an offline report that a browser loads."""

import json

import numpy as np
import pytest
from tests.helpers import loaded_images

from pgexplore.plots.figures import moving_average


def test_cartpole_figures_alone(tmp_path):
    from pgexplore.report.reproduce import reproduce

    report = reproduce(tmp_path / "cp", quick=True, only=["6.14"], log=lambda m: None)
    assert "id='fig6.14'" in report.read_text()


def test_moving_average_against_a_loop():
    x = np.random.default_rng(0).normal(size=(3, 40))
    expected = np.array([[x[r, max(0, t - 9): t + 1].mean() for t in range(40)] for r in range(3)])
    np.testing.assert_allclose(moving_average(x, 10), expected)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from pgexplore.report.reproduce import reproduce

    out = tmp_path_factory.mktemp("rep")
    return reproduce(out, quick=True, only=["6.1", "6.2", "6.13", "6.14"], log=lambda m: None)


def test_reproduce_writes_figures_data_and_report(report):
    figs = report.parent / "figures"
    for stem in ("fig6_2-recycling-regret", "fig6_13-cartpole-frames", "fig6_14-cartpole-curve"):
        for ext in ("png", "svg", "json"):
            assert (figs / f"{stem}.{ext}").stat().st_size > 0
    assert (figs / "fig6_13-cartpole-frames.gif").stat().st_size > 0
    text = report.read_text()
    for number in ("6.2", "6.13", "6.14"):
        assert f"id='fig{number}'" in text
    assert "Thesis:" in text and "this call: quick, 4 figures built" in text
    data = json.loads((figs / "fig6_14-cartpole-curve.json").read_text())
    assert np.array(data["balanced_timesteps"]).shape == (10, 300)
    for path in [*figs.glob("*.json"), *report.parent.rglob("summary.json")]:  # strict JSON
        json.loads(path.read_text(), parse_constant=lambda c, path=path: pytest.fail(f"{c} in {path}"))


def test_a_partial_call_keeps_the_other_figures(report, tmp_path):
    """`reproduce --only 6.14` after a larger call rebuilds 6.14 and keeps 6.2 and 6.13 in the
    report (on main 95cbd6e it wrote a one-figure report over the three-figure one)."""
    import shutil

    from pgexplore.report.reproduce import reproduce

    out = tmp_path / "rep"
    shutil.copytree(report.parent, out)
    before = (out / "figures" / "fig6_2-recycling-regret.figure.json").read_text()
    text = reproduce(out, quick=True, only=["6.14"], log=lambda m: None).read_text()
    for number in ("6.1", "6.2", "6.13", "6.14"):
        assert f"id='fig{number}'" in text, number
    assert "1 figure built, 3 kept from earlier calls" in text
    assert text.count("<td>quick</td>") == 4  # each figure's counts in the header table
    assert (out / "figures" / "fig6_2-recycling-regret.figure.json").read_text() == before
    # a figure whose files are gone is left out, not shown broken
    (out / "figures" / "fig6_2-recycling-regret.png").unlink()
    text = reproduce(out, quick=True, only=["6.14"], log=lambda m: None).read_text()
    assert "id='fig6.2'" not in text and "id='fig6.13'" in text


def test_report_loads_every_figure_in_headless_chromium(report, tmp_path):
    """Every image loads, and none reaches past the page: the transition graph is scaled to the
    page's width (on main 95cbd6e it was cut off on the right), its full-size SVG linked."""
    import shutil

    sizes, fit = loaded_images(report, tmp_path, probe="data-fit")
    assert len(sizes) >= 5
    for name, width, height, complete in sizes:
        assert complete and width > 0 and height > 0, name
    assert fit["over"] <= 0, fit
    if shutil.which("dot"):
        names = [s[0] for s in sizes]
        assert "fig6_1-graph.png" in names
        assert "<a href='figures/fig6_1-graph.svg'>Full-size SVG</a>" in report.read_text()


def test_a_figure_saved_twice_is_the_same_bytes(tmp_path):
    """No date and no random element ids: rebuilding a committed figure changes no byte."""
    from pgexplore.plots.figures import plt, save

    digests = []
    for name in ("a", "b"):
        fig, ax = plt.subplots()
        ax.plot(np.arange(5), np.arange(5) ** 2, label="x")
        ax.legend()
        digests.append([p.read_bytes() for p in save(fig, tmp_path / name)])
    assert digests[0] == digests[1]
    assert b"<dc:date>" not in digests[0][1]


def test_quick_legends_name_the_budget_the_runs_used():
    from pgexplore.experiments.chapter6 import figures

    for spec in figures(None):
        for panel in spec.panels:
            if "calls" not in panel.label:
                continue
            assert f"{panel.resolved(True).episodes:,} calls" in panel.title(True), panel.key
            assert f"{panel.config.episodes:,} calls" in panel.title(False), panel.key
