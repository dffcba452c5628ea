"""Every figure type the package draws, from real short runs, is readable at a glance: at least
MIN_PIXELS, its titles and legends whole inside the figure, and within each axes (with its
twins) no two series of the same colour and line style. And each says what a reader needs:
the behaviours named at their switch, the bands whole at the path's corners, the actual angle
against its reference, n/a for an actuator a variant lacks and the cost sum over what it has,
a sweep's spread on an honest scale with a note where a parameter does not act, and a short
run's or rig session's figures saying so rather than repeating a panel."""

import dataclasses

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba

from hapc_drake.cli.main import main
from hapc_drake.comparison.plots import comparison_figure
from hapc_drake.comparison.runner import variant_scenario
from hapc_drake.comparison.tables import (
    hpc_sums,
    hpc_to_hapc_changes,
    joint_muscles,
    normalised_table,
    write_comparison,
)
from hapc_drake.config.scenario import load_scenario
from hapc_drake.config.subject import MuscleParams
from hapc_drake.identification.fit import fit_recording
from hapc_drake.identification.plots import fit_figure
from hapc_drake.identification.protocol import make_schedule
from hapc_drake.identification.synthetic import QUICK_SPEC, synthetic_recording
from hapc_drake.ports import JOINT_NAMES
from hapc_drake.results import plots
from hapc_drake.results.session_figure import session_figure
from hapc_drake.results.tables import align, summary
from hapc_drake.sim.simulate import simulate
from hapc_drake.sweeping.analysis import findings_robustness
from hapc_drake.sweeping.command import case_row
from hapc_drake.sweeping.plots import findings_figure, sweep_figure
from hapc_drake.sweeping.runner import run_case
from hapc_drake.sweeping.spec import load_sweep
from hapc_drake.sweeping.tables import metric_values
from tests.helpers import tolerant_rig_scenario

MIN_PIXELS = (800, 500)  # width, height


def png_size(path) -> tuple[int, int]:
    """A PNG's width and height in pixels, from its header."""
    head = path.read_bytes()[16:24]
    return int.from_bytes(head[:4], "big"), int.from_bytes(head[4:], "big")


def styles(fig) -> dict[tuple, list[tuple[str, tuple]]]:
    """Per place in the figure (an axes and its twins), each labelled series' label and
    (colour, line style): lines, shaded areas and bars."""
    places: dict[tuple, list[tuple[str, tuple]]] = {}
    for ax in fig.axes:
        found = places.setdefault(tuple(np.round(ax.get_position().bounds, 3)), [])
        found += [(line.get_label(), (to_rgba(line.get_color(), line.get_alpha()),
                                      line.get_linestyle())) for line in ax.get_lines()]
        found += [(c.get_label(), (tuple(np.round(c.get_facecolor()[0], 3)), "area"))
                  for c in ax.collections if len(c.get_facecolor())]
        found += [(b.get_label(), (to_rgba(b.patches[0].get_facecolor()), b.patches[0].get_hatch()))
                  for b in ax.containers if len(b.patches)]
    return {k: [(n, s) for n, s in v if not n.startswith("_")] for k, v in places.items()}


def check_readable(fig, path) -> None:
    """`fig`, written to `path` by the package, is at least MIN_PIXELS, has its titles and
    legends inside it, and no two series of one axes (with its twins) share colour and style."""
    plots.save(fig, path)
    width, height = png_size(path)
    assert width >= MIN_PIXELS[0] and height >= MIN_PIXELS[1], (path.name, width, height)
    renderer = FigureCanvasAgg(fig).get_renderer()  # the figure as saved (closed: no canvas)
    box = fig.bbox.padded(1.0)
    whole = [*fig.texts, *fig.legends] + [a for ax in fig.axes for a in (ax.title,
                                                                         ax.get_legend()) if a]
    for artist in whole:
        if artist.get_visible() and (not hasattr(artist, "get_text") or artist.get_text()):
            extent = artist.get_window_extent(renderer)
            assert box.contains(extent.x0, extent.y0) and box.contains(extent.x1, extent.y1), (
                path.name, getattr(artist, "get_text", str)())
    for place, series in styles(fig).items():
        seen = [s for _, s in series]
        assert len(seen) == len(set(seen)), (path.name, place, series)


def legend_texts(ax) -> list[str]:
    """The labels of an axes' legend."""
    legend = ax.get_legend()
    return [t.get_text().replace("\n", " ") for t in legend.get_texts()] if legend else []


@pytest.fixture(scope="module")
def loaded():
    return load_scenario("high_low_error")


def test_a_runs_figures(loaded, tmp_path):
    """37 s: the behaviour switches at the human's 33rd cycle (35.2 s)."""
    t = align(simulate(loaded, duration_s=37.0), len(loaded.scenario.channels))
    labels = plots.run_labels(loaded)
    fig = plots.fig3_figure(t, labels)
    check_readable(fig, tmp_path / "fig3_adaptation.png")
    top = fig.axes[0]
    assert {x.get_text().strip() for x in top.texts} == {"high_error", "low_error"}
    assert "high_error 0.0–35.2 s, low_error 35.2–37.0 s" in fig.texts[0].get_text()
    gamma = next(ax for ax in fig.axes if ax.get_ylabel() == "FES ILC gain γ")
    shown = " ".join(legend_texts(gamma))
    for channel in ("hip_flexor_r", "hip_extensor_r", "quadriceps_r", "hamstrings_r"):
        assert shown.count(channel) == 2, (channel, shown)  # both phases, none hidden
    fig = plots.path_figure(t, labels)
    check_readable(fig, tmp_path / "path.png")
    left, right = (ax.get_position() for ax in fig.axes)
    assert right.x0 - left.x1 < 0.05  # no wide gap between the legs
    assert all(ax.get_legend() is None for ax in fig.axes)  # the legend is below, on no curve
    fig = plots.joints_figure(t, labels)
    check_readable(fig, tmp_path / "joints.png")
    assert [ax.get_title() for ax in fig.axes if ax.get_title()] == ["first 6 s", "last 6 s"]
    first = fig.axes[0]  # right hip, first 6 s: the intention, the actual angle, the reference
    window = t.time < t.time[0] + 6.0
    intended, actual, reference = first.get_lines()
    np.testing.assert_allclose(actual.get_ydata(), np.rad2deg(t.q[window, 0]))
    np.testing.assert_allclose(reference.get_ydata(), np.rad2deg(t.q_ref[window, 0]))
    np.testing.assert_allclose(intended.get_ydata(), np.rad2deg(t.q_intended[window, 0]))
    assert "intended" in intended.get_label()
    assert [c.get_label() for c in first.collections] == ["error ε = q_ref − q (shaded)"]


def test_the_path_band_is_every_point_within_its_radius():
    """By hand on a square: beyond a corner the distance is to the corner (round), not to the
    offset sides (which would cross)."""
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    x, y = np.array([15.0, 5.0, 5.0, 13.0, -2.0]), np.array([15.0, -3.0, 5.0, 4.0, 12.0])
    np.testing.assert_allclose(plots.distance_to_path(square, x, y),
                               [np.sqrt(50.0), 3.0, 5.0, 3.0, np.sqrt(8.0)])


def test_a_short_run_says_so(tmp_path):
    """0.9 s of high_low_error's walker with true muscles unlike the model's: no gait cycle
    completes, and the first and last seconds would be the same."""
    mismatch = load_scenario("model_mismatch")
    t = align(simulate(mismatch, duration_s=0.9), len(mismatch.scenario.channels))
    labels = plots.run_labels(mismatch)
    check_readable(plots.fitness_figure(t, labels), tmp_path / "fitness.png")
    fig = plots.fig3_figure(t, labels)
    check_readable(fig, tmp_path / "fig3_adaptation.png")
    assert "no gait cycle of the right leg completed" in fig.texts[0].get_text()
    gamma = next(ax for ax in fig.axes if ax.get_ylabel() == "FES ILC gain γ")
    assert legend_texts(gamma) == [  # all at 1 throughout (as in a short rig session): once
        "hip_flexor_r, hip_extensor_r, quadriceps_r, hamstrings_r: stance, swing (equal)"]
    fig = plots.joints_figure(t, labels)
    check_readable(fig, tmp_path / "joints.png")
    assert [ax.get_title() for ax in fig.axes if ax.get_title()] == [
        "the whole 0.9 s (shorter than 2 × 6 s: shown once)"]
    fig = plots.path_figure(t, labels)
    check_readable(fig, tmp_path / "path.png")
    assert "no whole cycle of high_error, low_error in this run" in " ".join(
        x.get_text().replace("\n", " ") for x in fig.axes[0].texts)


def test_the_comparison_shows_na_and_sums_over_what_each_variant_has(tmp_path):
    loaded = load_scenario("controller_comparison")
    k = len(loaded.scenario.channels)
    summaries = {}
    for v in loaded.scenario.variants:
        case = variant_scenario(loaded, v)
        log = simulate(case, duration_s=3.0)
        summaries[v] = summary(align(log, k), case, log.wall_s)
    by_joint = joint_muscles(loaded.scenario.channels, loaded.subject.muscles)
    table = normalised_table(summaries, by_joint)
    rows = {r["variant"]: r for r in table}
    assert rows["HAPC"]["sum_over"] == rows["HPC"]["sum_over"] == "error+exo+stim+fatigue"
    assert rows["EPC"]["sum_over"] == "error+exo" and rows["FPC"]["sum_over"] == \
        "error+stim+fatigue"
    assert rows["EPC"]["sum_norm"] == pytest.approx(rows["EPC"]["error_norm"]
                                                    + rows["EPC"]["exo_norm"])
    fig = comparison_figure(table, "controller_comparison: variants normalised to HAPC")
    check_readable(fig, tmp_path / "comparison.png")
    bars, sums = fig.axes
    heights = {b.get_label(): len(b.patches) for b in bars.containers}
    assert heights == {"HAPC": 4, "HPC": 4, "EPC": 2, "FPC": 3}  # no bar for what it lacks
    assert [x.get_text() for x in bars.texts if not x.get_text()[0].isdigit()] == ["n/a"] * 3
    assert [x.get_text() for x in sums.get_xticklabels()][2] == "EPC\nerror + exo"
    write_comparison(tmp_path, table, None, "controller_comparison")
    md = (tmp_path / "comparison.md").read_text()
    assert "| EPC | " in md and "| n/a | n/a | " in md and " | error+exo | 2 |" in md


def test_hpc_sums_beside_the_papers_by_hand():
    """HAPC's hip exo 5 vs HPC's 10 (−50 %), error 1.1 vs 1 (+10 %); the paper's −49 % and
    +10 % give HPC / HAPC = 100/51 + 100/110."""
    pilot = load_scenario("pilot_experiment")
    muscles = joint_muscles(pilot.scenario.channels, pilot.subject.muscles)

    def run(error, exo, stim, fatigue):
        names = ["quadriceps_r", "hamstrings_r", "quadriceps_l", "hamstrings_l"]
        return {"whole_run": {"rms_tracking_error_deg": dict(zip(JOINT_NAMES, error, strict=True)),
                              "rms_exo_torque_nm": dict(zip(JOINT_NAMES, exo, strict=True)),
                              "rms_stimulation_us": dict(zip(names, stim, strict=True)),
                              "mean_fatigue": dict(zip(names, fatigue, strict=True))}}

    summaries = {"HAPC": run([1.1, 2, 1.1, 2], [5, 4, 5, 4], [80] * 4, [0.01] * 4),
                 "HPC": run([1.0, 2, 1.0, 2], [10, 8, 10, 8], [100] * 4, [0.02] * 4)}
    changes = hpc_to_hapc_changes(summaries, muscles, pilot.scenario.reported_changes_percent)
    sums = {r["joint"]: r for r in hpc_sums(changes)}
    hip = sums["right_hip"]
    assert hip["over"] == "error+exo" and hip["hapc"] == 2.0
    assert hip["hpc"] == pytest.approx(1.0 / 1.1 + 2.0)
    assert hip["paper_hpc"] == pytest.approx(100 / 110 + 100 / 51)
    knee = sums["left_knee"]  # the paper's knee error is per leg: +8 % on the left
    assert knee["over"] == "error+exo+stim+fatigue"
    assert knee["paper_hpc"] == pytest.approx(100 / 108 + 100 / 42 + 100 / 84 + 100 / 63)


def sweep_rows(tmp_path, text: str) -> tuple[list[str], list[dict]]:
    """A sweep file's swept paths and rows, its cases run one after another (as a worker runs
    them, without the cluster)."""
    file = tmp_path / "sweep.yaml"
    file.write_text(text)
    sweep = load_sweep(str(file))
    return sweep.paths, [case_row(c, metric_values(run_case(c.id, c.loaded).summary))
                         for c in sweep.cases]


def test_sweep_figures(tmp_path):
    """φ_e (which acts only in HAPC) × a patient's stiffness, the four variants, one seed."""
    paths, rows = sweep_rows(
        tmp_path, "name: phi\nscenario: controller_comparison\nduration_s: 1.5\n"
        "variants: [HAPC, HPC, EPC, FPC]\nanalysis: findings\ngrid:\n"
        "  controller.phi_e: [0.9, 0.98]\n  human.behaviours[0].stiffness_scale: [0.8, 1.0]\n")
    lines = {"rms_tracking_error_deg": "",
             "rms_exo_torque_nm": "n/a for FPC, it has no exoskeleton"}
    for metric, lacking in lines.items():  # against φ_e, the band over the stiffness
        fig = sweep_figure("phi", paths[:1], rows, metric)
        check_readable(fig, tmp_path / f"sweep_{metric}.png")
        ax = fig.axes[0]
        low, high = ax.get_ylim()
        assert high - low >= 0.1 * max(r["metrics"][metric] for r in rows)  # noise stays small
        assert lacking in ax.get_xlabel()  # no line for what a variant lacks, and said so
        for variant in ("HPC", "EPC", "FPC"):  # a flat line, or none where the metric is n/a
            assert f"controller.phi_e does not act in {variant}" in ax.get_xlabel() or \
                f"n/a for {variant}" in ax.get_xlabel()
        hpc = next(line for line in ax.get_lines() if line.get_label().startswith("HPC"))
        assert hpc.get_linestyle() == ":"
    fig = sweep_figure("phi", paths, rows, "rms_stimulation_us")  # heat maps, one per variant
    check_readable(fig, tmp_path / "sweep_rms_stimulation_us.png")
    epc = next(ax for ax in fig.axes if ax.get_title().startswith("EPC"))
    assert "n/a for EPC, it has no FES" in epc.texts[0].get_text().replace("\n", " ")
    check_readable(findings_figure(paths, findings_robustness(rows, paths)),
                   tmp_path / "findings.png")


def test_the_identification_fit_figure(tmp_path):
    truth = MuscleParams()  # Table I's quadriceps
    recording = synthetic_recording(truth, 400.0, 5.0, 0, make_schedule(QUICK_SPEC), 10.0)
    result = fit_recording(recording, dataclasses.asdict(truth), "test", n_starts=1)
    title = ("quadriceps_r from recording.csv: NOT USED (the fitted values are out of range: "
             "muscles.quadriceps_r.t_fat_s must be in [0.1, 3600] s, got 5000.0)")
    check_readable(fit_figure(result, title), tmp_path / "fit.png")


@pytest.mark.timing  # a rig session, paced to the wall clock
def test_a_rig_sessions_figure(tmp_path):
    session = tmp_path / "session"
    assert main(["rig", str(tolerant_rig_scenario(tmp_path)), "--duration", "1", "--no-view",
                 "--no-animation", "--out", str(session), "--quiet"]) == 0
    channels = list(load_scenario(str(session / "scenario.yaml")).scenario.channels)
    fig = session_figure(session, channels, 5.0, 490.0)
    check_readable(fig, tmp_path / "rig_session.png")
    assert "above the scale" in " ".join(legend_texts(fig.axes[0]))  # the budget is far above
