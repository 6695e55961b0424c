"""The figures cstsim writes, checked as a reader looks at them.

Every PNG that the commands write (``cstsim run`` on each built-in scenario, ``cstsim
replay`` and ``cstsim fit`` on the shipped log, each sensitivity method on a small
study) is caught at ``savefig`` with the Figure that made it, drawn, and checked by
:func:`figure_problems`:

- every axis that shows data and has tick labels has a label with a unit in brackets
  (``[kN m]``, ``[-]`` for a pure number), unless its tick labels are words (factor
  names: categories, not a quantity) or its label is in :data:`UNITLESS` with the
  reason; an axis without tick labels shares its scale with an axes in its column (x)
  or row (y) that shows them; no axis shows an offset or multiplier text (``1e6``),
  which would change the unit the label states;
- no text (titles, labels, tick labels, legends, annotations) extends outside the
  figure, no two overlap, and a text of an axes lies inside the axes box, or wholly
  outside it if it is marked so (:data:`cstsim.model.figures.OUTSIDE_AXES`), as a
  legend of an axes does inside it;
- no text is smaller than 7 pt;
- an axes with a legend, or an axes and its twin, list every line they plot in a
  legend.

A deliberately bad figure shows that the check fails where it should.
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Annotation, Text
from matplotlib.transforms import Bbox

from cstsim.cli import main
from cstsim.model.figures import OUTSIDE_AXES, plt, provenance

UNIT = re.compile(r"\[[^\[\]]+\]")
NUMBER = re.compile(r"^[−+-]?(\d[\d,]*\.?\d*|\.\d+)([eE][−+-]?\d+)?\s*%?$")
# axis labels that name a quantity without a unit, each with the reason
UNITLESS = {
    "number of runs": "a count of runs (the Monte Carlo histogram) has no unit",
}
SMALLEST_FONT = 7.0  # pt
SLACK = 1.0  # px: boxes that touch do not overlap


# ---- the check ------------------------------------------------------------------------


def _shown_ticklabels(axis) -> list[Text]:
    if not axis.get_visible():
        return []
    labels = []
    for tick in axis._update_ticks():  # the ticks drawn: those within the view limits
        for lab in (tick.label1, tick.label2):
            if lab.get_visible() and lab.get_text().strip():
                labels.append(lab)
    return labels


def _name(ax) -> str:
    title = ax.get_title() or ax.get_title("left") or ax.get_ylabel() or ax.get_xlabel()
    return repr(" ".join(title.split())[:40])


def _texts(fig: Figure) -> list[tuple[str, object, object]]:
    """(description, artist, owning axes or None) of every visible, non-empty text and
    legend of ``fig``."""
    found: list[tuple[str, object, object]] = []

    def add(what, artist, ax=None):
        if artist.get_visible() and (not isinstance(artist, Text) or artist.get_text().strip()):
            found.append((what, artist, ax))

    for t in fig.texts:
        add(f"figure text {t.get_text()[:50]!r}", t)
    for leg in fig.legends:
        add("figure legend", leg)
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for t in (ax.title, ax._left_title, ax._right_title):
            add(f"title of {_name(ax)}", t, ax)
        if ax.axison:
            for axis, which in ((ax.xaxis, "x"), (ax.yaxis, "y")):
                if not axis.get_visible():
                    continue
                add(f"{which} label of {_name(ax)}", axis.label, ax)
                add(f"{which} offset text of {_name(ax)}", axis.get_offset_text(), ax)
                for lab in _shown_ticklabels(axis):
                    add(f"{which} tick label {lab.get_text()!r} of {_name(ax)}", lab, ax)
        for t in ax.texts:
            add(f"text {t.get_text()[:40]!r} in {_name(ax)}", t, ax)
        if ax.get_legend() is not None:
            add(f"legend of {_name(ax)}", ax.get_legend(), ax)
    return found


def _extent(artist, renderer) -> Bbox:
    if isinstance(artist, Annotation):  # the text, not its line to the point it names
        return Text.get_window_extent(artist, renderer)
    return artist.get_window_extent(renderer)


def _overlap(a: Bbox, b: Bbox) -> bool:
    return min(a.x1, b.x1) - max(a.x0, b.x0) > SLACK and min(a.y1, b.y1) - max(a.y0, b.y0) > SLACK


def _inside(a: Bbox, box: Bbox) -> bool:
    return (
        a.x0 >= box.x0 - SLACK
        and a.y0 >= box.y0 - SLACK
        and a.x1 <= box.x1 + SLACK
        and a.y1 <= box.y1 + SLACK
    )


def _font_problems(texts) -> list[str]:
    problems = []
    for what, artist, _ in texts:
        inner = (
            [*artist.get_texts(), artist.get_title()] if isinstance(artist, Legend) else [artist]
        )
        for t in inner:
            if t.get_text().strip() and t.get_fontsize() < SMALLEST_FONT:
                problems.append(f"{what}: {t.get_fontsize():g} pt is below {SMALLEST_FONT:g} pt")
    return problems


def _placement_problems(fig: Figure, texts, renderer) -> list[str]:
    problems = []
    boxes = [(what, artist, ax, _extent(artist, renderer)) for what, artist, ax in texts]
    for what, artist, ax, box in boxes:
        if not _inside(box, fig.bbox):
            problems.append(f"{what} extends outside the figure")
        if ax is None:
            continue
        in_axes = isinstance(artist, Legend) or artist in ax.texts
        if in_axes and artist.get_gid() == OUTSIDE_AXES:
            if _overlap(box, ax.bbox):
                problems.append(f"{what} is marked to lie outside its axes but covers it")
        elif in_axes and not _inside(box, ax.bbox):
            problems.append(f"{what} leaves the axes box")
    for i, (what, _, _, box) in enumerate(boxes):
        for other, _, _, box2 in boxes[i + 1 :]:
            if _overlap(box, box2):
                problems.append(f"{what} overlaps {other}")
    return problems


def _column(a, b) -> bool:
    return abs(a.bbox.x0 - b.bbox.x0) <= 2 and abs(a.bbox.x1 - b.bbox.x1) <= 2


def _row(a, b) -> bool:
    return abs(a.bbox.y0 - b.bbox.y0) <= 2 and abs(a.bbox.y1 - b.bbox.y1) <= 2


def _axis_problems(ax) -> list[str]:
    problems = []
    # a colour bar has one scale, along its length; its other axis is empty by design
    bar = getattr(ax, "_colorbar", None)
    for which, axis, siblings, aligned in (
        ("x", ax.xaxis, ax.get_shared_x_axes().get_siblings(ax), _column),
        ("y", ax.yaxis, ax.get_shared_y_axes().get_siblings(ax), _row),
    ):
        if bar is not None and axis is not bar.long_axis:
            continue
        shown = _shown_ticklabels(axis)
        if shown:
            if not any(NUMBER.match(t.get_text().strip()) for t in shown):
                continue  # words: categories, not a quantity
            label = " ".join(axis.get_label_text().split())
            if not UNIT.search(label) and label not in UNITLESS:
                problems.append(
                    f"{which} axis of {_name(ax)}: label {label!r} has no unit in brackets"
                )
            offset = axis.get_offset_text().get_text().strip()
            if offset:
                problems.append(
                    f"{which} axis of {_name(ax)} shows the multiplier {offset!r}: the unit "
                    "of its label is not the unit of its numbers"
                )
            continue
        readable = [
            b
            for b in siblings
            if b is not ax
            and b.get_visible()
            and b.axison
            and aligned(ax, b)
            and _shown_ticklabels(b.xaxis if which == "x" else b.yaxis)
        ]
        if not readable:
            problems.append(
                f"{which} axis of {_name(ax)} has no tick labels, nor has an axes in its "
                f"{'column' if which == 'x' else 'row'} that shares it"
            )
    return problems


def _data_lines(ax):
    # lines in data coordinates: not the event markers (axvline, axhline)
    return [ln for ln in ax.get_lines() if ln.get_transform() == ax.transData]


def _legend_problems(fig: Figure) -> list[str]:
    problems = []
    groups: list[list] = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for g in groups:
            if ax in g[0]._twinned_axes.get_siblings(g[0]):
                g.append(ax)
                break
        else:
            groups.append([ax])
    for g in groups:
        legends = [a.get_legend() for a in g if a.get_legend() is not None]
        lines = [ln for a in g for ln in _data_lines(a)]
        plotting = [a for a in g if _data_lines(a)]
        if not legends and len(plotting) < 2:
            continue
        listed = {t.get_text() for leg in legends for t in leg.get_texts()}
        for ln in lines:
            if ln.get_label() not in listed:
                problems.append(
                    f"{_name(ln.axes)}: a line ({ln.get_label()!r}) has no legend entry"
                    + (" (an axes and its twin need one legend)" if len(g) > 1 else "")
                )
    return problems


def figure_problems(fig: Figure) -> list[str]:
    """Everything :func:`figure_problems` finds wrong with ``fig`` (see the module's
    text), as one sentence each; an empty list for a good figure."""
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)  # a figure closed after it was saved: drawn as savefig drew it
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    texts = _texts(fig)
    problems = _font_problems(texts) + _placement_problems(fig, texts, renderer)
    for ax in fig.axes:
        if ax.get_visible() and ax.axison and ax.has_data():
            problems += _axis_problems(ax)
    return problems + _legend_problems(fig)


# ---- every figure cstsim writes ------------------------------------------------------------

WRITTEN: dict[Path, Figure] = {}


@pytest.fixture(scope="module")
def record():
    """Catch every figure written to a PNG, with the file's path."""
    save = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        WRITTEN[Path(fname)] = self
        return save(self, fname, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", savefig)
        yield WRITTEN


def _run(*args) -> None:
    assert main([str(a) for a in args]) == 0, args


def _pngs(folder: Path, record) -> dict[str, Figure]:
    """The figures behind the PNG files in ``folder``: every file was caught.

    A run's files are written into a fresh hidden folder beside ``folder``
    (``.NAME.*.part``) that then takes its place (cstsim.files.RunOutput): a figure is
    caught under that folder's path."""
    files = sorted(folder.glob("*.png"))
    assert files, folder

    def caught(f: Path) -> Figure | None:
        if f in record:
            return record[f]
        staged = [
            r
            for r in record
            if r.name == f.name
            and r.parent.parent == folder.parent
            and r.parent.name.startswith(f".{folder.name[:40]}.")
            and r.parent.name.endswith(".part")
        ]
        return record[staged[-1]] if staged else None

    figs = {f.name: caught(f) for f in files}
    missing = [name for name, fig in figs.items() if fig is None]
    assert not missing, f"PNG files written without a Figure caught: {missing}"
    return {name: fig for name, fig in figs.items() if fig is not None}


SCENARIOS = (
    "belt-3km-head-tail",
    "belt-3km-start",
    "cst-start",
    "cst-start-dol",
    "cst-start-dol-curve",
    "gear-ramp",
    "thermal-step",
    "torque-step",
)


@pytest.fixture(scope="module")
def runs(record, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    figs = {}
    for name in SCENARIOS:
        _run("run", name, "--out", out / name)
        pngs = _pngs(out / name, record)
        figs[name] = pngs["overview.png"]
        if "belt.png" in pngs:  # the elastic belt's heat map
            figs[f"{name}/belt"] = pngs["belt.png"]
        if "drives.png" in pngs:  # several drives on the belt
            figs[f"{name}/drives"] = pngs["drives.png"]
    return figs


def test_the_builtin_scenarios_are_all_checked(capsys):
    _run("scenarios")
    listed = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert sorted(listed) == sorted(SCENARIOS)


@pytest.mark.parametrize("name", SCENARIOS)
def test_run_overview_reads_well(runs, name):
    assert figure_problems(runs[name]) == []


def test_belt_heatmap_reads_well(runs):
    assert figure_problems(runs["belt-3km-start/belt"]) == []


def test_drives_figure_reads_well(runs):
    assert figure_problems(runs["belt-3km-head-tail/drives"]) == []


@pytest.fixture(scope="module")
def replayed(record, tmp_path_factory):
    out = tmp_path_factory.mktemp("replay")
    _run("replay", "site-log-synthetic", "--out", out)
    return _pngs(out, record)


def test_replay_figures_read_well(replayed):
    assert set(replayed) == {"overview.png", "engagement1.png", "engagement2.png"}
    for name, fig in replayed.items():
        assert figure_problems(fig) == [], name


@pytest.fixture(scope="module")
def fitted(record, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit")
    _run("fit", "site-log-synthetic", "--free", "F_spring,C2", "--out", out)
    return _pngs(out, record)


def test_fit_figure_reads_well(fitted):
    assert set(fitted) == {"residuals.png"}
    assert figure_problems(fitted["residuals.png"]) == []


OAT_STUDY = """
[study]
name = "oat-figures"
scenario = "thermal-step"
outputs = ["peak_disc_temperature", "clutch_heat"]
[study.overrides]
"thermal.htc_delay" = "2 s"
[oat]
steps = [0.2, -0.2]
series_points = 121
"""
# five factors: three columns, the third ending a row above the bottom
OAT_FACTORS = (
    "thermal.ambient_temperature",
    "thermal.htc_scale",
    "thermal.separator_thickness",
    "thermal.separator_heat_capacity",
    "thermal.htc_delay",
)


def _small_global_study(folder: Path) -> Path:
    """The shipped cst-start-uncertainty (eight factors) with tiny samples."""
    from cstsim.files import builtin_path

    text = builtin_path("studies", "cst-start-uncertainty").read_text()
    for old, new in (
        ("[sobol]\nn = 1024", "[sobol]\nn = 4"),
        ("[morris]\ntrajectories = 30", "[morris]\ntrajectories = 2"),
        ("[mc]\nn = 1000", '[mc]\nn = 12\ntemperature_limit = "140 degC"'),
    ):
        assert old in text, old
        text = text.replace(old, new)
    path = folder / "small-uncertainty.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def studies(record, tmp_path_factory):
    """Every figure of each sensitivity method, by method and file name."""
    out = tmp_path_factory.mktemp("studies")
    oat = out / "oat.toml"
    oat.write_text(
        OAT_STUDY + "".join(f'[[factor]]\nname = "{f}"\nrelative = 0.1\n' for f in OAT_FACTORS)
    )
    small = _small_global_study(out)
    figs = {}
    for method, study in (("oat", oat), ("sobol", small), ("morris", small), ("mc", small)):
        _run("sensitivity", method, study, "--out", out / method, "--workers", "1")
        figs[method] = _pngs(out / method, record)
    return figs


def test_each_sensitivity_method_writes_figures_that_read_well(studies):
    assert set(studies["oat"]) == {
        "curves.png",
        "tornado.png",
        *(f"curves_{f}.png" for f in OAT_FACTORS),
    }
    assert set(studies["sobol"]) == {"sobol.png"}
    assert set(studies["morris"]) == {"morris.png"}
    assert set(studies["mc"]) == {"bands.png"}
    for method, figs in studies.items():
        for name, fig in figs.items():
            assert figure_problems(fig) == [], f"{method}: {name}"


@pytest.fixture(scope="module")
def sweeps(record, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweeps")
    one = ["--vary", "controller.ramp_time=30s..90s:4", "--limit", "disc_temperature<=125degC"]
    two = [*one[:2], "--vary", "load.scale=0.9..1.1:3", "--set", "scenario.duration=100"]
    figs = {}
    for name, args in (("line", one), ("contour", two)):
        _run("sweep", "cst-start", *args, "--out", out / name)
        figs[name] = _pngs(out / name, record)["sweep.png"]
    return figs


def test_sweep_figures_read_well(sweeps):
    for name, fig in sweeps.items():
        assert figure_problems(fig) == [], name
        assert fig.texts[0].get_text().startswith("sweep of cst-start on cst-example")


@pytest.fixture(scope="module")
def duty_figure(record, tmp_path_factory):
    out = tmp_path_factory.mktemp("duty")
    _run("duty", "--params", "cst-example-cooled", "--starts", "3", "--out", out / "duty")
    return _pngs(out / "duty", record)["duty.png"]


def test_duty_figure_reads_well(duty_figure):
    assert figure_problems(duty_figure) == []
    assert duty_figure.texts[0].get_text().startswith("duty of cst-start on cst-example-cooled")


# ---- each fix of the figures --------------------------------------------------------------


def _axes_with_ylabel(fig: Figure, start: str):
    return next(a for a in fig.axes if a.get_ylabel().startswith(start))


def _legend_texts(*axes) -> list[str]:
    return [t.get_text() for a in axes if a.get_legend() for t in a.get_legend().get_texts()]


def test_an_axes_and_its_twin_share_one_legend(runs):
    fig = runs["cst-start"]
    pressure = _axes_with_ylabel(fig, "pressure")
    force = _axes_with_ylabel(fig, "applied force")
    assert force in pressure._twinned_axes.get_siblings(pressure)
    listed = _legend_texts(pressure, force)
    assert {"clutch pressure", "valve command", "applied force (right)"} <= set(listed)
    temp, power = _axes_with_ylabel(fig, "temperature"), _axes_with_ylabel(fig, "clutch power")
    assert "clutch power (right)" in _legend_texts(temp, power)


def test_event_names_sit_above_the_top_panel_clear_of_legends(runs):
    fig = runs["cst-start"]
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    top = fig.axes[0]
    names = {t.get_text(): t for a in fig.axes for t in a.texts}
    assert set(names) == {"belt starts", "lockup"}  # once, on the top panel
    legends = [a.get_legend().get_window_extent(renderer) for a in fig.axes if a.get_legend()]
    for t in names.values():
        box = t.get_window_extent(renderer)
        assert t.axes is top and box.y0 >= top.bbox.y1 - SLACK  # above the axes box
        assert not any(_overlap(box, leg) for leg in legends)
    # the event lines go through every panel
    assert all(
        sum(ln.get_transform() != a.transData for ln in a.get_lines()) == 2 for a in fig.axes[:5]
    )


def test_the_capacity_band_leaves_the_clutch_torque_visible(runs):
    fig = runs["torque-step"]
    ax = _axes_with_ylabel(fig, "torque")
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    clutch = lines["clutch"]
    (cap_label,) = [k for k in lines if k.startswith("clutch capacity")]
    cap = lines[cap_label]
    # in torque-step the two coincide: the band is wide and pale under the line
    assert np.allclose(cap.get_ydata(), clutch.get_ydata(), rtol=1e-3)
    assert "= clutch torque" in cap_label
    assert cap.get_linewidth() >= 3 * clutch.get_linewidth()
    assert cap.get_zorder() < clutch.get_zorder() and cap.get_alpha() < 0.5
    # and both colours are on the picture, in the torque panel
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float)
    box = ax.bbox
    h = img.shape[0]
    panel = img[int(h - box.y1) : int(h - box.y0), int(box.x0) : int(box.x1)]

    def count(color, alpha=1.0):
        rgb = np.array(matplotlib.colors.to_rgb(color)) * 255 * alpha + 255 * (1 - alpha)
        return int((np.abs(panel - rgb).max(axis=-1) < 12).sum())

    assert count(clutch.get_color()) > 200
    assert count(cap.get_color(), cap.get_alpha()) > 200


def test_the_replayed_torque_after_lockup_is_the_transmitted_one(replayed):
    fig = replayed["engagement1.png"]
    ax = _axes_with_ylabel(fig, "clutch torque")
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert "model" not in lines  # no curve is just "model"
    slipping = lines["model, slipping (pressure, Eq. 4.4)"]
    (capacity,) = [ln for k, ln in lines.items() if "capacity while locked" in k]
    (static,) = [ln for k, ln in lines.items() if "transmitted, also when locked" in k]
    t = np.asarray(slipping.get_xdata())
    after = np.isfinite(capacity.get_ydata())
    lockup = t[after][0]
    late = t > lockup + 2  # well after lockup
    assert late.any() and np.isnan(np.asarray(slipping.get_ydata())[late]).all()
    # the model's value while locked is the capacity, about 120 kN m; what the clutch
    # transmits then is the static torque from the input power, about 36 kN m
    assert np.nanmin(np.asarray(capacity.get_ydata())[late]) > 100
    assert np.asarray(static.get_ydata())[late] == pytest.approx(36, abs=4)
    assert "locked" in _legend_texts(ax)


def test_the_fit_shows_each_engagement_in_its_own_panel(fitted):
    fig = fitted["residuals.png"]
    data = [a for a in fig.axes if a.has_data()]
    assert len(data) == 4  # torque and residual, for each of the two engagements
    for a in data:
        x0, x1 = a.get_xlim()
        assert x1 - x0 < 120  # an engagement lasts about 60 s: no empty stretch between
        for ln in a.get_lines():
            if ln.get_marker() not in ("None", "", None):
                assert ln.get_markersize() >= 3
    title = fig.get_suptitle()
    assert "return_spring_force = " in title and " kN" in title  # with its unit
    assert "residual std" in title and "kN m" in title
    assert "fit to site-log-synthetic.csv on cst-example" in title


def test_each_column_of_the_oat_curves_shows_its_time_scale(studies):
    fig = studies["oat"]["curves.png"]
    fig.canvas.draw()
    panels = [a for a in fig.axes if a.axison and a.has_data()]
    assert len(panels) == len(OAT_FACTORS)
    columns: dict[int, list] = {}
    for a in panels:
        columns.setdefault(round(a.bbox.x0), []).append(a)
    assert len(columns) == 3
    for col in columns.values():
        lowest = min(col, key=lambda a: a.bbox.y0)
        assert _shown_ticklabels(lowest.xaxis) and lowest.get_xlabel() == "time [s]"


def test_morris_effects_carry_the_outputs_units(studies):
    fig = studies["morris"]["morris.png"]
    units = {a.get_title(): (a.get_xlabel(), a.get_ylabel()) for a in fig.axes}
    assert units["peak_disc_temperature"][1] == "σ of the elementary effects [K]"
    assert units["clutch_heat"][0].endswith("[MJ]")
    assert units["lockup_time"][1].endswith("[s]")
    names = [t.get_text() for a in fig.axes for t in a.texts]
    assert len(names) == 3 * 8  # every factor named in each panel, none overlapping (above)


def test_figures_have_report_sizes(runs, replayed, fitted, studies):
    figs = [*runs.values(), *replayed.values(), *fitted.values()]
    figs += [f for group in studies.values() for f in group.values()]
    for fig in figs:
        width, height = fig.get_size_inches()
        assert 8 <= width <= 14 and 3 <= height <= 12, fig.get_suptitle()
        assert fig.get_layout_engine() is not None  # constrained layout


# ---- provenance in every title --------------------------------------------------------------


def test_the_provenance_line_names_set_source_and_overrides(tmp_path):
    pset = _pset("cst-example")
    assert provenance("cst-start", pset) == "cst-start on cst-example"
    assert (
        provenance("cst-start", pset, {"thermal.htc": "375", "clutch.return_spring_force": 18000.0})
        == "cst-start on cst-example · thermal.htc=375, clutch.return_spring_force=18 kN"
    )
    copy = tmp_path / "my-drive.toml"
    copy.write_text('[set]\nname = "cst-example"\nbase = "cst-example"\n')
    assert provenance("cst-start", _pset(copy)) == "cst-start on cst-example (my-drive.toml)"
    many = {f"thermal.parameter_{i}": f"{i} W/m^2/K" for i in range(9)}
    text = provenance("cst-start", pset, many)
    assert len(text) <= 90 and text.endswith(" more") and "…" in text
    kept = text.count("=")
    assert text.endswith(f"… +{9 - kept} more")
    # a subject longer than the line, with no overrides (a study named by a long path)
    long = provenance("study /" + "x" * 200, pset)
    assert len(long) <= 90 and long.startswith("study /xx") and long.endswith("…")


def test_four_different_runs_carry_four_different_titles(tmp_path):
    import cstsim

    copy = tmp_path / "site.toml"
    copy.write_text('[set]\nname = "cst-example"\nbase = "cst-example"\n')
    results = [
        cstsim.simulate("cst-start", duration=20),
        cstsim.simulate("cst-start", overrides={"thermal.htc": 375}, duration=20),
        cstsim.simulate(
            "cst-start", overrides={"clutch.return_spring_force": "18 kN"}, duration=20
        ),
        cstsim.simulate("cst-start", copy, duration=20),
    ]
    titles = []
    for r in results:
        fig = r.plot()
        titles.append(fig.get_suptitle().splitlines()[0])
        plt.close(fig)
    assert len(set(titles)) == 4, titles
    assert titles[1].endswith("· thermal.htc=375")
    assert titles[2].endswith("· clutch.return_spring_force=18 kN")
    assert titles[3] == "cst-start on cst-example (site.toml)"


def test_every_figure_title_begins_with_its_provenance(runs, replayed, fitted, studies):
    for name, fig in runs.items():  # "scenario" or "scenario/belt"
        assert fig.get_suptitle().startswith(f"{name.split('/')[0]} on "), name
    for fig in [*replayed.values(), *fitted.values()]:
        assert " of site-log-synthetic.csv on cst-example" in fig.get_suptitle() or (
            "fit to site-log-synthetic.csv on cst-example" in fig.get_suptitle()
        )
    for figs in studies.values():
        for name, fig in figs.items():
            first = fig.get_suptitle().splitlines()[0]
            assert first.startswith(
                (
                    "study oat-figures: thermal-step on ivanovic2009 · thermal.htc_delay=2 s",
                    "study cst-start-uncertainty: cst-start on cst-example",
                )
            ), (name, first)


# ---- the check can fail ---------------------------------------------------------------


def _bad_figure() -> Figure:
    fig, (a, b) = plt.subplots(1, 2, figsize=(5, 3))
    a.plot([0, 1], [0, 1], label="speed")
    a.set_xlabel("time [s]")
    a.set_ylabel("sigma")  # no unit
    a.text(0.5, 0.5, "first label", transform=a.transAxes)
    a.text(0.52, 0.52, "second label", transform=a.transAxes)  # on top of the first
    a.text(3.0, 0.5, "off the axes")  # data coordinates beyond the limits
    b.plot([0, 1], [5e6, 6e6])
    b.set_xlabel("time [s]")
    b.set_ylabel("heat [J]")  # the axis shows a multiplier (1e6)
    tw = b.twinx()
    tw.plot([0, 1], [1, 2], color="C3")  # no legend for the axes and its twin
    tw.set_ylabel("power [kW]", fontsize=5)  # too small
    fig.suptitle("a title much too long for a figure four inches wide, clipped at both ends")
    return fig


def test_the_check_catches_a_bad_figure():
    problems = figure_problems(_bad_figure())
    text = "\n".join(problems)
    assert "figure text 'a title much too long" in text and "outside the figure" in text
    assert "overlaps" in text and "'first label'" in text and "'second label'" in text
    assert "label 'sigma' has no unit" in text
    assert "'off the axes'" in text and "leaves the axes box" in text
    assert "multiplier" in text
    assert "5 pt is below 7 pt" in text
    assert "no legend entry" in text and "twin" in text
    plt.close("all")


def test_the_check_passes_a_good_figure():
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("time [s]")
    ax.set_ylabel("torque [kN m]")
    fig.suptitle(provenance("cst-start", _pset("cst-example")), fontsize=9)
    assert figure_problems(fig) == []
    plt.close(fig)


def _pset(name):
    from cstsim.model.params import load_parameter_set

    return load_parameter_set(name)


OPT_STUDY = """
[optimise]
name = "fig"
scenario = "cst-start"
duration = "120 s"
objectives = ["clutch_heat", "peak_disc_temperature"]
constraints = ["lockup_time <= 70 s"]
[nsga2]
population = 8
generations = 3
[[variable]]
name = "controller.ramp_time"
low = "30 s"
high = "60 s"
[[variable]]
name = "controller.pretension_speed"
low = 0
high = 0.2
[[variable]]
name = "controller.pretension_time"
low = "0 s"
high = "10 s"
"""


def test_optimise_figures_read_well(record, tmp_path):
    study = tmp_path / "fig.toml"
    study.write_text(OPT_STUDY)
    _run("optimise", study, "--out", tmp_path / "opt", "--workers", "1")
    figs = _pngs(tmp_path / "opt", record)
    assert set(figs) == {"search.png", "profiles.png", "best_vs_default.png"}
    for name, fig in figs.items():
        assert figure_problems(fig) == [], name


def test_history_figure_reads_well(record, tmp_path):
    """``cstsim history --figure``: heat and peak per start of the observer's store (drawn
    here from a table of starts as the store gives it)."""
    import pandas as pd

    from cstsim.cli.observe import _figure

    starts = pd.DataFrame(
        {
            "drive": ["CV-101"] * 3 + ["CV-102"] * 3,
            "start_no": [1, 2, 3] * 2,
            "heat_model": [14.9e6, 15.1e6, 14.7e6, 13.2e6, 13.9e6, 13.5e6],
            "peak_disc_temperature": [121.0, 124.5, 119.8, 110.2, 115.0, 112.3],
        }
    )
    path = tmp_path / "starts.png"
    _figure(starts, str(path))
    assert figure_problems(record[path]) == []
