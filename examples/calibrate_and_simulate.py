"""Calibrate a synthetic subject and simulate them: the isometric identification protocol
(§III-C) played to two right-leg knee muscles with known parameters, each fitted, the fits
written into a new subject file, and the paper's high/low-error run with that subject.

The steps are the package's: the schedule (`hapc_drake.identification.protocol`, shortened
here to 100 µs steps, 12 s rests, a 120 s fatigue test and 66 s of recovery probes at 50 Hz),
a synthetic recording from the known parameters
(`hapc_drake.identification.synthetic.synthetic_recording`, 5 N sensor noise), the fit
(`fit.fit_recording`, starting from the bundled pilot's Table I values, β held at them) and
the subject file (`subject_update.update_subject`). Then `hapc_drake.run("high_low_error",
subject=...)` simulates the subject twice with the true muscles as the simulated subject's
(`true_muscle_overrides`): once with the controller's model calibrated (the new file), once
uncalibrated (the pilot's), to show what the calibration buys the controller's fatigue
estimate.

Run it from the checkout: `python examples/calibrate_and_simulate.py` (about 15 s here); it
writes results/calibrate_and_simulate/ with the schedule, the recordings, the subject file
(subject.yaml; subject.yaml.bak is the file before the second muscle was written), the fitted
against the true parameters (parameters.csv), a fit figure per muscle, the two runs' folders
and their metrics (runs.csv)."""

import dataclasses as dc
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only
import pandas as pd  # noqa: E402

import hapc_drake  # noqa: E402
from hapc_drake.identification.fit import fit_recording  # noqa: E402
from hapc_drake.identification.model import muscle_from  # noqa: E402
from hapc_drake.identification.plots import figure_fit  # noqa: E402
from hapc_drake.identification.protocol import (  # noqa: E402
    ProtocolSpec,
    make_schedule,
    write_schedule,
)
from hapc_drake.identification.recording import write_recording  # noqa: E402
from hapc_drake.identification.subject_update import base_entry, update_subject  # noqa: E402
from hapc_drake.identification.synthetic import synthetic_recording  # noqa: E402

OUT = Path("results/calibrate_and_simulate")
SCENARIO = "high_low_error"
SPEC = ProtocolSpec(step_us=100.0, step_rest_s=12.0, fatigue_s=120.0, recovery_s=66.0,
                    rate_hz=50.0)  # 319 s instead of the paper's 689 s
F_MAX_N, NOISE_N = 350.0, 5.0
# The synthetic subject's true muscles (SI; β as the pilot's, since one stimulation frequency
# cannot identify it): a quicker-tiring quadriceps and a slower-recovering hamstrings than
# the pilot's Table I entries.
TRUTH = {
    "quadriceps_r": {"u_thr_us": 150.0, "u_sat_us": 650.0, "t_fat_s": 30.0, "t_rec_s": 90.0,
                     "t_rise_s": 0.18, "t_fall_s": 0.12, "t_e_s": 0.0, "mu_min": 0.10},
    "hamstrings_r": {"u_thr_us": 200.0, "u_sat_us": 550.0, "t_fat_s": 40.0, "t_rec_s": 120.0,
                     "t_rise_s": 0.22, "t_fall_s": 0.10, "t_e_s": 0.0, "mu_min": 0.15},
}
PRIOR = ("t_rise_s", "t_fall_s", "t_e_s", "t_fat_s", "t_rec_s", "mu_min", "beta")


def calibrate(subject: Path) -> pd.DataFrame:
    """Record, fit and write each muscle of TRUTH into `subject`; the fitted against the true
    parameters, with the fit's standard errors and statuses."""
    schedule = make_schedule(SPEC)
    write_schedule(schedule, OUT / "schedule.csv")
    print(f"schedule: {schedule.duration_s:.0f} s at {SPEC.rate_hz:g} Hz")
    rows = []
    for seed, (channel, true) in enumerate(TRUTH.items()):
        base, source = base_entry(channel, subject)  # the pilot's entry: the starting values
        truth = dc.replace(base, **true)
        recording = synthetic_recording(truth, F_MAX_N, NOISE_N, seed, schedule)
        write_recording(recording, OUT / f"{channel}.csv")
        prior = {n: getattr(base, n) for n in PRIOR}
        result = fit_recording(recording, prior, f"from {source}", n_starts=2)
        update_subject(subject, channel, muscle_from(result.theta, base), "synthetic")
        figure_fit(result, OUT / f"{channel}.fit.png", f"{channel}: synthetic recording")
        for name, e in result.estimates.items():
            value = {"f_max_n": F_MAX_N, "offset_n": 0.0}.get(name, getattr(truth, name, None))
            rows.append({"muscle": channel, "parameter": name, "true": value,
                         "fitted": e.value, "se": e.se, "status": e.status})
    return pd.DataFrame(rows)


def fitness_error(run) -> float:
    """RMS of the controller's μ estimate − the true μ over the calibrated muscles."""
    per = run.summary["whole_run"]["rms_fitness_error"]
    return math.sqrt(sum(per[c] ** 2 for c in TRUTH) / len(TRUTH))


def main() -> tuple[pd.DataFrame, pd.DataFrame]:
    """Calibrate, then simulate the subject with the calibrated and the pilot's model."""
    OUT.mkdir(parents=True, exist_ok=True)
    subject = OUT / "subject.yaml"
    subject.unlink(missing_ok=True)  # a new file each time (no .bak of a previous run's)
    params = calibrate(subject)
    params.to_csv(OUT / "parameters.csv", index=False)
    print("fitted against true (β held at the pilot's; T_fat and μ_min given that β):")
    print(params.to_string(index=False, float_format="%.4g"))

    truth = {f"true_muscle_overrides.{c}.{n}": v for c, p in TRUTH.items() for n, v in p.items()}
    runs = []
    for model, file in (("calibrated", subject), ("pilot", "pilot")):
        run = hapc_drake.run(SCENARIO, subject=file, overrides=truth)
        run.write(OUT / model, animation=False, force=True)
        overall = run.summary["whole_run"]["overall"]
        runs.append({"model": model, "error_deg": overall["rms_tracking_error_deg"],
                     "exo_nm": overall["rms_exo_torque_nm"],
                     "stim_us": overall["rms_stimulation_us"],
                     "fitness_error": fitness_error(run)})
    table = pd.DataFrame(runs)
    table.to_csv(OUT / "runs.csv", index=False)
    return params, table


if __name__ == "__main__":
    print(main()[1].to_string(index=False, float_format="%.4g"))
