"""`hapc plot DIR` as a user runs it: a simulation's, a rig session's, a comparison's and a
sweep's figures redrawn from their files alone (the same figures, only PNGs touched), folders
from another version plotted as far as their data goes, with notes, and refusals in one line;
and ticks.csv read back equals the run it was written from."""

import json
import os
import shutil
import socket
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from hapc_drake.cli.main import main
from hapc_drake.config.data_files import scenarios_dir
from hapc_drake.config.scenario import load_scenario
from hapc_drake.results.folder_labels import folder_labels
from hapc_drake.results.plots import run_labels
from hapc_drake.results.tables import align, write_results
from hapc_drake.results.ticks_csv import read_table, ticks_from_csv
from hapc_drake.sim.simulate import simulate
from hapc_drake.sweeping.tables import read_cases_csv, write_cases_csv
from tests.helpers import tolerant_rig_scenario

RUN_FIGURES = ["fig3_adaptation.png", "joints.png", "path.png"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def pngs(folder: Path) -> list[str]:
    """The PNG files below `folder`, by relative path."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*.png"))


def data_files(folder: Path) -> dict[str, bytes]:
    """Every file below `folder` that is not a figure, with its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.suffix != ".png"}


def share_differing(a: Path, b: Path) -> float:
    """The share of pixels two PNGs of the same size differ in (1 if their sizes differ)."""
    x, y = mpimg.imread(a), mpimg.imread(b)
    return 1.0 if x.shape != y.shape else float((np.abs(x - y).max(axis=2) > 0).mean())


def without_figures(source: Path, folder: Path) -> dict[str, Path]:
    """A copy of `source` without its PNGs; returns the originals' paths by relative path."""
    shutil.copytree(source, folder)
    originals = {name: source / name for name in pngs(source)}
    for name in originals:
        (folder / name).unlink()
    return originals


def rewrite_ticks(folder: Path, drop: str | None = None, add: str | None = None) -> None:
    """ticks.csv as another version would write it: without column `drop`, with `add`."""
    lines = (folder / "ticks.csv").read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, name in enumerate(header) if name != drop]
    rows = [[line.split(",")[i] for i in keep] + ([] if add is None else ["1.5"])
            for line in lines]
    rows[0] = [header[i] for i in keep] + ([] if add is None else [add])
    (folder / "ticks.csv").write_text("\n".join(",".join(r) for r in rows) + "\n")


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A short `hapc simulate high_low_error`, as a user runs it."""
    out = tmp_path_factory.mktemp("plot") / "run"
    assert main(["simulate", "high_low_error", "--duration", "3", "--out", str(out),
                 "--quiet"]) == 0
    return out


def test_plot_redraws_a_run_from_its_files(run, tmp_path, capsys):
    folder = tmp_path / "run"
    originals = without_figures(run, folder)
    assert sorted(originals) == RUN_FIGURES
    data = data_files(folder)
    capsys.readouterr()
    assert main(["plot", str(folder)]) == 0
    out, err = capsys.readouterr()
    assert f"{folder} (run high_low_error (HAPC)): fig3_adaptation.png, path.png, joints.png" \
        in out and "drew 3 figure(s) in place" in out
    assert err == ""
    assert pngs(folder) == RUN_FIGURES
    assert data_files(folder) == data  # no data file touched
    for name, original in originals.items():
        assert (folder / name).read_bytes().startswith(PNG_MAGIC)
        assert mpimg.imread(folder / name).shape == mpimg.imread(original).shape
    # ticks.csv holds 6 significant digits: the redrawn figures are the run's own
    assert share_differing(folder / "joints.png", originals["joints.png"]) < 0.005
    assert share_differing(folder / "path.png", originals["path.png"]) < 0.005
    # K and γ come from cycles.csv, so they end with the last whole cycle (~0.8 s of 3 s)
    assert share_differing(folder / "fig3_adaptation.png",
                           originals["fig3_adaptation.png"]) < 0.1


def test_ticks_csv_reads_back_as_the_run(tmp_path, loaded):
    """40 s: the behaviour switches at the human's 33rd cycle, each leg ends ~20 cycles."""
    log = simulate(loaded, duration_s=40.0)
    write_results(tmp_path, loaded, log)
    channels = list(loaded.scenario.channels)
    t = align(log, len(channels))
    read = ticks_from_csv(tmp_path, channels)
    # per tick only on the rig; the figures do not use them
    assert sorted(read.missing) == ["complete", "rms_exo", "rms_fes"]
    r = read.ticks
    for name in ("time", "q", "q_ref", "err", "exo_torque", "pulse_width", "activation",
                 "fitness", "true_fitness", "r_fesb"):
        np.testing.assert_allclose(getattr(r, name), getattr(t, name), rtol=1e-5, atol=1e-6,
                                   err_msg=name)
    for name in ("phase", "cycle", "behaviour"):
        np.testing.assert_array_equal(getattr(r, name), getattr(t, name), err_msg=name)
    assert set(np.unique(t.behaviour)) == {0, 1}
    # K and γ from cycles.csv: each cycle's value through its last tick, unknown after the
    # leg's last whole cycle
    _, cycles, _ = read_table(tmp_path / "cycles.csv")
    for leg, joints, side in ((0, [0, 1, 4, 5], "_r"), (1, [2, 3, 6, 7], "_l")):
        last = max(float(e) for e, g in zip(cycles["t_end"], cycles["leg"], strict=True)
                   if g == ("right", "left")[leg])
        known = t.time <= last + 1e-9
        np.testing.assert_allclose(r.stiffness[known][:, joints], t.stiffness[known][:, joints],
                                   rtol=1e-5)
        assert np.isnan(r.stiffness[~known][:, joints]).all() and (~known).any()
        mine = [m for m, c in enumerate(channels) if c.endswith(side)]
        np.testing.assert_allclose(r.gamma[known][:, :, mine], t.gamma[known][:, :, mine],
                                   rtol=1e-5)


def test_labels_read_leniently_equal_the_checked_scenario(run):
    header = read_table(run / "ticks.csv")[0]
    labels, notes = folder_labels(run, header)
    assert notes == []
    assert labels == run_labels(load_scenario(str(run / "scenario.yaml")))


def test_a_folder_of_another_version_plots_what_it_can(run, tmp_path, capsys):
    folder = tmp_path / "other"
    without_figures(run, folder)
    rewrite_ticks(folder, drop="exo_torque_right_knee", add="future_signal")
    scenario = folder / "scenario.yaml"
    scenario.write_text(scenario.read_text().replace(
        "controller:\n", "future_field: 3\ncontroller:\n  new_gain: 2\n"))
    capsys.readouterr()
    assert main(["plot", str(folder)]) == 0
    out, err = capsys.readouterr()
    assert pngs(folder) == ["joints.png", "path.png"]
    assert err.splitlines() == [
        f"hapc: note: {folder}: fig3_adaptation.png not drawn: missing ticks.csv column "
        "exo_torque_right_knee"]
    assert "drew 2 figure(s)" in out


def test_unknown_columns_and_fields_are_ignored_and_a_lost_scenario_falls_back(run, tmp_path,
                                                                             capsys):
    folder = tmp_path / "other"
    without_figures(run, folder)
    rewrite_ticks(folder, add="future_signal")
    (folder / "scenario.yaml").unlink()
    capsys.readouterr()
    assert main(["plot", str(folder), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert pngs(folder) == RUN_FIGURES
    assert err.splitlines() == [
        f"hapc: note: {folder}: scenario.yaml missing: names from summary.json and "
        "ticks.csv, defaults for the bands"]
    assert out == "drew 3 figure(s) in place\n"  # --quiet: no list of folders
    # the channels came from ticks.csv, the behaviours from summary.json: the same figures
    assert share_differing(folder / "path.png", run / "path.png") < 0.005


def test_fitness_png_of_a_model_mismatch_run(tmp_path, capsys):
    out = tmp_path / "mismatch"
    assert main(["simulate", "model_mismatch", "--duration", "2", "--out", str(out),
                 "--quiet"]) == 0
    assert "fitness.png" in pngs(out)
    original = tmp_path / "fitness.png"
    shutil.move(out / "fitness.png", original)
    assert main(["plot", str(out), "--quiet"]) == 0
    # μ moves by ~1e-5 in 2 s, where ticks.csv's 6 significant digits show as small steps
    assert share_differing(out / "fitness.png", original) < 0.05
    rewrite_ticks(out, drop="true_fitness_quadriceps_r")  # an earlier version had none
    capsys.readouterr()
    assert main(["plot", str(out), "--quiet"]) == 0
    assert "fitness.png not drawn: missing ticks.csv column true_fitness_quadriceps_r" \
        in capsys.readouterr().err


@pytest.mark.timing  # a rig session, or a run paced to the wall clock
def test_a_rig_session_plots_as_hapc_report_drew_it(tmp_path, capsys):
    tolerant = tolerant_rig_scenario(tmp_path)  # a stall of this machine must not stop it
    session = tmp_path / "session"
    assert main(["rig", str(tolerant), "--duration", "2.5", "--no-view", "--out", str(session),
                 "--quiet"]) == 0
    folder = tmp_path / "again"
    originals = without_figures(session, folder)  # drawn by the session's report
    assert sorted(originals) == sorted([*RUN_FIGURES, "rig_session.png"])
    capsys.readouterr()
    assert main(["plot", str(folder)]) == 0
    assert f"{folder} (rig session rig_emulated (HAPC))" in capsys.readouterr().out
    for name, original in originals.items():  # the same reader and figures: the same pixels
        assert share_differing(folder / name, original) == 0.0, name


def test_a_comparison_plots_with_its_variants_into_a_new_folder(tmp_path, capsys):
    text = (scenarios_dir() / "controller_comparison.yaml").read_text()
    short = tmp_path / "short.yaml"
    short.write_text(text.replace("cycles: 32", "cycles: 2").replace(
        "variants: [HAPC, HPC, EPC, FPC]", "variants: [HAPC, FPC]"))
    folder = tmp_path / "cmp"
    assert main(["compare", str(short), "--out", str(folder), "--jobs", "2", "--quiet"]) == 0
    expected = ["FPC/" + f for f in RUN_FIGURES] + ["HAPC/" + f for f in RUN_FIGURES] + [
        "comparison.png"]
    assert pngs(folder) == expected
    before = {name: (folder / name).read_bytes() for name in pngs(folder)}
    data = data_files(folder)
    new = tmp_path / "figures"
    capsys.readouterr()
    assert main(["plot", str(folder), "--out", str(new)]) == 0
    out = capsys.readouterr().out
    assert f"{new} (comparison controller_comparison): comparison.png" in out
    assert f"{new / 'FPC'} (run controller_comparison_FPC (FPC)): " in out
    assert f"drew 7 figure(s) into {new}" in out
    assert pngs(new) == expected and not (new / "INCOMPLETE").exists()
    assert data_files(new) == {}  # figures only
    assert {name: (folder / name).read_bytes() for name in pngs(folder)} == before
    assert data_files(folder) == data
    assert share_differing(new / "comparison.png", folder / "comparison.png") == 0.0
    # the table from comparison.csv when comparison.json is gone (another version)
    (folder / "comparison.json").unlink()
    for name in pngs(folder):
        (folder / name).unlink()
    assert main(["plot", str(folder), "--quiet"]) == 0
    assert pngs(folder) == expected
    assert share_differing(new / "comparison.png", folder / "comparison.png") < 0.005


def sweep_rows() -> list[dict]:
    """Cases of a 2 × 2 patient grid × 4 variants whose metrics follow from the values."""
    rows, n = [], 0
    for a in (0.6, 1.0):
        for b in (-16.0, -8.0):
            for v, scale in (("HAPC", 1.0), ("HPC", 1.05), ("EPC", 3.0), ("FPC", 1.2)):
                n += 1
                metrics = {"rms_tracking_error_deg": round(scale * a, 4),
                           "rms_exo_torque_nm": round(scale * -b, 4),
                           "rms_stimulation_us": round(100 * scale, 4),
                           "mean_fatigue": round(0.01 * scale, 6)}  # as cases.csv holds them
                rows.append({"case": f"c{n:04d}", "values": {"p.a": a, "p.b": b}, "seed": 1,
                             "variant": v, "status": "ok", "error": "", "metrics": metrics})
    rows[-1] = {**rows[-1], "status": "failed", "error": "diverged"}
    del rows[-1]["metrics"]
    return rows


def test_a_sweep_plots_from_cases_csv_with_its_kept_cases(run, tmp_path, capsys):
    folder = tmp_path / "sweep"
    folder.mkdir()
    (folder / "sweep.yaml").write_text("name: tiny\nanalysis: findings\nfuture: 1\n")
    rows = sweep_rows()
    write_cases_csv(folder / "cases.csv", ["p.a", "p.b"], rows)
    assert read_cases_csv(folder / "cases.csv") == (["p.a", "p.b"], rows)
    shutil.copytree(run, folder / "cases" / "c0001" / "results")
    for name in RUN_FIGURES:
        (folder / "cases" / "c0001" / "results" / name).unlink()
    capsys.readouterr()
    assert main(["plot", str(folder)]) == 0
    out, err = capsys.readouterr()
    assert pngs(folder) == [f"cases/c0001/results/{f}" for f in RUN_FIGURES] + [
        "findings.png", "sweep_mean_fatigue.png", "sweep_rms_exo_torque_nm.png",
        "sweep_rms_stimulation_us.png", "sweep_rms_tracking_error_deg.png"]
    assert f"{folder} (sweep tiny): sweep_rms_tracking_error_deg.png" in out
    assert err == ""


def test_a_folder_that_is_not_a_results_folder_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("no results here\n")
    assert main(["plot", str(tmp_path)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"hapc: error: {tmp_path}: not a results folder")
    assert main(["plot", str(tmp_path / "notes.txt")]) == 2
    assert capsys.readouterr().err.startswith(f"hapc: error: {tmp_path / 'notes.txt'}: is a file")


def test_nothing_to_draw_is_an_error(run, tmp_path, capsys):
    folder = tmp_path / "broken"
    without_figures(run, folder)
    (folder / "ticks.csv").write_text("time,q_right_hip\n")
    assert main(["plot", str(folder)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [f"hapc: error: {folder}: nothing can be drawn: {folder / 'ticks.csv'}: no "
                   "complete tick row"]


def test_out_must_be_new_or_empty_and_apart_from_dir(run, tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("mine\n")
    assert main(["plot", str(run), "--out", str(taken)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"hapc: error: --out {taken}: folder exists "
                                               "and is not empty")
    assert [p.name for p in taken.iterdir()] == ["keep.txt"]
    assert main(["plot", str(run), "--out", str(run / "figures"), "--force"]) == 2
    assert "must be a folder outside" in capsys.readouterr().err
    assert not (run / "figures").exists()
    # in place, every figure file is checked before the first is drawn
    folder = tmp_path / "locked"
    shutil.copytree(run, folder)
    before = {name: (folder / name).read_bytes() for name in pngs(folder)}
    (folder / "path.png").chmod(0o444)
    assert main(["plot", str(folder)]) == 2
    assert capsys.readouterr().err == (f"hapc: error: redrawing {folder / 'path.png'}: is "
                                       "read-only; make it writable or choose another file (or "
                                       "draw the figures elsewhere with --out)\n")
    assert {name: (folder / name).read_bytes() for name in pngs(folder)} == before


def test_a_folder_being_written_is_refused_and_an_interrupted_one_plotted(run, tmp_path,
                                                                          capsys):
    folder = tmp_path / "claimed"
    without_figures(run, folder)
    marker = folder / "INCOMPLETE"
    host = socket.gethostname()
    marker.write_text(f"command: hapc simulate\npid: {os.getppid()}\nhost: {host}\n"
                      "started: now\n")  # a live process of this host: still writing
    assert main(["plot", str(folder)]) == 2
    assert "a run is writing it now" in capsys.readouterr().err
    assert pngs(folder) == []
    marker.write_text(f"command: hapc simulate\npid: 999999999\nhost: {host}\nstarted: then\n")
    assert main(["plot", str(folder)]) == 0
    assert "holds an unfinished run" in capsys.readouterr().err
    assert pngs(folder) == RUN_FIGURES and marker.is_file()
    json.loads((folder / "summary.json").read_text())  # data untouched and still whole
