"""Where the time of a compare's figures and of a tune goes: each part timed where it runs.

    python benchmarks/phases.py figures FOLDER [--scenario N]   # a compare's folder (its recordings)
    python benchmarks/phases.py tune [--trials N] [--jobs N]     # 10 s ARHFPC trials, paper_sim

`figures` draws one scenario's figures (grid.figures.scenario_figures) into a temporary
folder and prints the CPU seconds (this process's) of its parts: reading the recordings,
making the figures, their legends and footers, and savefig, split into matplotlib's
constrained layout, the figure's draws and the PNG's encoding. `tune` runs a tune
(grid.tune.run_tune, `--record none`) and prints the wall seconds of its parts in the
client: opening the study, the sampler's asks, the tells, the progress lines, the rounds
(asks and tells inside them included) and the closing figures. Parts nest; shares of a
whole are not meant to add up.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _timed(spent: dict[str, float], clock: Callable[[], float], owner: Any, name: str, label: str) -> None:
    """Replace owner.name by a wrapper adding its time by `clock` to spent[label]."""
    original = getattr(owner, name)

    @functools.wraps(original)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = clock()
        try:
            return original(*args, **kwargs)
        finally:
            spent[label] = spent.get(label, 0.0) + clock() - start

    setattr(owner, name, wrapper)


def figures(folder: Path, scenario: int) -> dict[str, float]:
    import matplotlib.backends.backend_agg as agg
    import matplotlib.figure as mfigure
    import matplotlib.layout_engine as layout
    import PIL.Image

    from puma_contact.grid import figures as figs

    spent: dict[str, float] = {}
    clock = time.process_time
    for owner, name, label in (
        (figs, "_load", "read the recordings"),
        (figs, "new_figure", "new_figure (subplots)"),
        (figs, "legend_below", "legend_below"),
        (figs, "_footer", "_footer"),
        (mfigure.Figure, "savefig", "savefig"),
        (layout.ConstrainedLayoutEngine, "execute", "  constrained layout"),
        (mfigure.Figure, "draw", "  Figure.draw (the layout's dry run and the real one)"),
        (agg.FigureCanvasAgg, "print_png", "  print_png (its draw and the encoding)"),
        (PIL.Image.Image, "save", "  PNG encoding (PIL)"),
    ):
        _timed(spent, clock, owner, name, label)
    recordings = {p.stem.split("_", 1)[1]: p for p in sorted(folder.glob(f"s{scenario}_*.mcap"))}
    with tempfile.TemporaryDirectory(prefix="phases-") as out:
        start = clock()
        figs.scenario_figures(recordings, scenario, Path(out))
        spent["all of scenario_figures"] = clock() - start
    return spent


def tune(trials: int, jobs: int) -> dict[str, float]:
    import optuna

    from puma_contact.grid import figures as figs
    from puma_contact.grid import tune as tune_mod
    from puma_contact.settings import resolve, search_space

    spent: dict[str, float] = {}
    clock = time.perf_counter
    for owner, name, label in (
        (tune_mod, "_open_study", "open the study"),
        (optuna.study.Study, "ask", "asks"),
        (optuna.study.Study, "tell", "tells"),
        (tune_mod, "_progress_line", "progress lines"),
        (tune_mod, "_run_round", "rounds"),
        (tune_mod, "_finish", "finish"),
        (figs, "tune_figures", "  its figures"),
    ):
        _timed(spent, clock, owner, name, label)
    base = resolve(overrides={"controller": "arhfpc", "config": "paper_sim", "duration": 10.0})
    options = tune_mod.TuneOptions(base, tuple(search_space(base, {})), trials, jobs=jobs, record="none")
    with tempfile.TemporaryDirectory(prefix="phases-") as out:
        start = clock()
        tune_mod.run_tune(options, Path(out), report=lambda _line: None)
        spent["all of run_tune"] = clock() - start
    spent["trials per minute"] = 60.0 * trials / spent["all of run_tune"]
    return spent


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    f = sub.add_parser("figures")
    f.add_argument("folder", type=Path)
    f.add_argument("--scenario", type=int, default=1)
    t = sub.add_parser("tune")
    t.add_argument("--trials", type=int, default=20)
    t.add_argument("--jobs", type=int, default=2)
    args = p.parse_args(argv)
    if args.what == "figures":
        spent, unit = figures(args.folder, args.scenario), "CPU s"
    else:
        spent, unit = tune(args.trials, args.jobs), "wall s"
    for label, value in spent.items():
        print(f"{label:55s} {value:7.2f} {'' if label == 'trials per minute' else unit}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
