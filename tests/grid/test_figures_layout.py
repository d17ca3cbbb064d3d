"""The figures' layout (issue 26): nothing leaves the canvas and no legend hides the data.

Every kind of figure is drawn from a short compare's real runs, a real sweep and feasibility analysis. The
figures are kept open at the moment they are saved (pyplot's close is held back), drawn, and
each artist's window extent is compared with the canvas; each legend's box with the data
points of its axes in display coordinates.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import puma_contact
from puma_contact.grid import feasibility, figures
from puma_contact.grid.compare import GridOptions, run_sweep
from puma_contact.settings import resolve

COMMAND_COMPARE = (
    "puma-contact compare --controllers arhfpc,pd --scenarios 1,3 --duration 1.5 --jobs 2 "
    "--out recordings/results/plate/compare_d1"
)
# The command line of docs/results.md's sweeps: the footer is as long as theirs.
SWEEP = (
    "puma-contact sweep --param d_scale --values 0,0.1,0.25,0.5,1 --scenario 1 --duration 30 --jobs 2 "
    "--out recordings/results/plate/sweep"
)
LEGEND_SHARE = 0.01  # the largest share of an axes' data points a legend may cover
SLACK = 1.0  # px: rounding of the extents


def _kept(draw, *args, **kwargs) -> dict[str, plt.Figure]:
    """{file stem: figure} of the figures `draw(*args, **kwargs)` saves, kept open as they were
    saved, at the file's resolution (text does not scale exactly with it: the extents are
    measured at the file's). `draw` returns the files written, or a grid's (rows, files)."""
    kept: list[plt.Figure] = []
    save = Figure.savefig

    def savefig(fig: Figure, *a, **kw) -> None:
        save(fig, *a, **kw)
        dpi = kw.get("dpi", "figure")
        fig.set_dpi(fig.dpi if dpi == "figure" else dpi)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plt, "close", lambda fig=None: kept.append(fig))
        mp.setattr(Figure, "savefig", savefig)
        paths = draw(*args, **kwargs)
    paths = paths[-1] if isinstance(paths, tuple) else paths
    return {Path(p).stem: fig for p, fig in zip(paths, kept, strict=True)}


def _feasibility_figure(result: dict, folder: Path) -> list[Path]:
    feasibility.figure(result, folder / "feasibility.png")
    return [folder / "feasibility.png"]


@pytest.fixture(scope="module")
def drawn(tmp_path_factory) -> dict[str, plt.Figure]:
    """{name: figure} of every kind: the compare's (scenarios 1 and 3), the sweep's, feasibility's."""
    folder = tmp_path_factory.mktemp("layout")
    plt.rcParams["figure.max_open_warning"] = 0  # they are all kept open until the tests end
    out: dict[str, plt.Figure] = {}
    for scenario in (1, 3):
        # The compare's runs, as its workers record them (s<scenario>_<controller>.mcap), without
        # its own figures and ideal trackers; 1.5 s: above 2 * BINS samples, so the compare
        # panels draw their min-max bands too.
        recs = {c: folder / f"s{scenario}_{c}.mcap" for c in ("arhfpc", "pd")}
        for c, path in recs.items():
            puma_contact.run(controller=c, scenario=scenario, duration=1.5, out=path, keep_rows=False)
        out |= _kept(figures.scenario_figures, recs, scenario, folder, COMMAND_COMPARE)
    sweep = tmp_path_factory.mktemp("sweep")
    options = GridOptions(jobs=1)  # the figures are drawn in this process
    out |= _kept(run_sweep, "d_scale", [0.0, 0.5], ["arhfpc", "pd"], {"duration": 0.3}, sweep, options, command=SWEEP)
    out |= _kept(_feasibility_figure, feasibility.analyse(resolve(overrides={"duration": 2.0})), folder)
    yield out
    for fig in out.values():
        plt.close(fig)


def test_every_kind_of_figure_is_drawn(drawn):
    kinds = {name.rsplit("_s", 1)[0] for name in drawn if name.endswith(("_s1", "_s3"))}
    assert kinds == set(figures.PAPER_FIGURES)
    assert {f"{m}_vs_d_scale" for m in ("i_rse", "force_rms", "saturation_share")} <= set(drawn)
    assert "feasibility" in drawn


def _outside(fig: plt.Figure) -> list[str]:
    """The artists whose drawn extent leaves the canvas."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    boxes = [(f"axes {ax.get_title() or ax.get_ylabel()!r}", ax.get_tightbbox(renderer)) for ax in fig.axes]
    boxes += [(f"text {t.get_text()[:40]!r}", t.get_window_extent(renderer)) for t in fig.texts if t.get_text()]
    boxes += [("figure legend", leg.get_window_extent(renderer)) for leg in fig.legends]
    size = f"canvas {canvas.width:.0f} x {canvas.height:.0f}"
    return [
        f"{name}: {box.x0:.0f}..{box.x1:.0f} x {box.y0:.0f}..{box.y1:.0f} px, {size}"
        for name, box in boxes
        if box is not None
        and (
            box.x0 < canvas.x0 - SLACK
            or box.y0 < canvas.y0 - SLACK
            or box.x1 > canvas.x1 + SLACK
            or box.y1 > canvas.y1 + SLACK
        )
    ]


def _inside(box, xy: np.ndarray) -> np.ndarray:
    return (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)


def _covered(fig: plt.Figure) -> list[str]:
    """Legends that cover more than LEGEND_SHARE of the data points of their axes."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    found = []
    for ax in fig.axes:
        legend = ax.get_legend()
        points = [
            line.get_transform().transform(np.column_stack([line.get_xdata(), line.get_ydata()]).astype(float))
            for line in ax.get_lines()
            if len(line.get_xdata()) > 2  # data, not the limits' and faults' straight lines
        ]
        if legend is None or not points:
            continue
        xy = np.concatenate(points)
        xy = xy[np.isfinite(xy).all(axis=1) & _inside(ax.bbox, xy)]  # the points drawn
        if len(xy) == 0:
            continue
        share = float(np.mean(_inside(legend.get_window_extent(renderer), xy)))
        if share > LEGEND_SHARE:
            found.append(f"{ax.get_title() or ax.get_ylabel()!r}: the legend covers {100 * share:.0f} % of the points")
    return found


def test_no_artist_leaves_the_canvas(drawn):
    problems = {name: p for name, fig in drawn.items() if (p := _outside(fig))}
    assert not problems, problems


def test_no_legend_hides_the_data(drawn):
    problems = {name: p for name, fig in drawn.items() if (p := _covered(fig))}
    assert not problems, problems
