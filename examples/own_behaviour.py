"""Your own simulated patient: the diagrams built from Python, and the paper's high/low-error
scenario run with a patient of your own, whose knee flexes much less in swing than the bundled
high-error patient's, against the bundled behaviour.

It builds the station (`hapc_drake.station.make_station`) and the controller
(`hapc_drake.controller.make_controller`), wires them by port name as
`hapc_drake.sim.simulate.assemble` does, prints their ports and simulates the wired diagram for
two seconds itself; then it changes the first behaviour of the loaded scenario with
`dataclasses.replace` (the knee's swing deviation twice as deep, −24° instead of −12°),
simulates both patients with `hapc_drake.run` and compares the knees' RMS tracking error and
RMS exo torque per behaviour.

Run it from the checkout: `python examples/own_behaviour.py` (about 12 s here); it writes
results/own_behaviour/ with the two runs' folders, a table (own_behaviour.csv) and a figure
(own_behaviour.png)."""

import dataclasses as dc
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import DiagramBuilder  # noqa: E402

import hapc_drake  # noqa: E402
from hapc_drake.body.plant import apply_integrator  # noqa: E402
from hapc_drake.controller import connect_station, make_controller  # noqa: E402
from hapc_drake.ports import JOINT_NAMES  # noqa: E402
from hapc_drake.sim.station import start_on_intention  # noqa: E402
from hapc_drake.station import make_station  # noqa: E402

OUT = Path("results/own_behaviour")
SCENARIO = "high_low_error"
KNEE_SWING_DEG = -24.0  # the bundled high-error patient's: −12° (+ = more flexion)
KNEES = ("right_knee", "left_knee")


def ports(system) -> tuple[list[str], list[str]]:
    """A system's input and output port names."""
    return ([system.get_input_port(i).get_name() for i in range(system.num_input_ports())],
            [system.get_output_port(i).get_name() for i in range(system.num_output_ports())])


def build_and_step(loaded, seconds: float = 2.0) -> float:
    """The station and the controller wired by port name (what `assemble` does, without its
    loggers), simulated for `seconds`; prints the ports and returns the right knee's angle
    (rad) at the end."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", make_station(loaded))
    controller = builder.AddNamedSystem("controller", make_controller(loaded))
    connect_station(builder, station, controller)  # joints → controller, commands → station
    diagram = builder.Build()
    for name, system in (("station", station), ("controller", controller)):
        inputs, outputs = ports(system)
        print(f"{name} inputs:  {', '.join(inputs)}")
        print(f"{name} outputs: {', '.join(outputs)}")
    simulator = Simulator(diagram)
    apply_integrator(simulator, loaded.scenario.plant)
    context = simulator.get_mutable_context()
    start_on_intention(station, context)  # the legs where the patient means to start
    simulator.AdvanceTo(seconds)
    q = station.GetOutputPort("joint.position").Eval(station.GetMyContextFromRoot(context))
    return float(q[JOINT_NAMES.index("right_knee")])


def own_patient(loaded):
    """The scenario with the first behaviour's knee deviation in swing twice as deep."""
    first, *rest = loaded.scenario.human.behaviours
    deviations = [dc.replace(d, amplitude_deg=KNEE_SWING_DEG) if d.joint == "knee" else d
                  for d in first.deviations]
    mine = dc.replace(first, name="stiff_knee_swing", deviations=deviations)
    human = dc.replace(loaded.scenario.human, behaviours=[mine, *rest])
    return dc.replace(loaded, scenario=dc.replace(loaded.scenario, human=human))


def knee_rows(label: str, run) -> list[dict]:
    """Per behaviour, the knees' RMS tracking error (deg) and RMS exo torque (N·m), the mean
    of both legs."""
    rows = []
    for i, (behaviour, m) in enumerate(run.summary["behaviours"].items()):
        rows.append({"patient": label, "stretch": i + 1, "behaviour": behaviour,
                     "knee_error_deg": float(np.mean([m["rms_tracking_error_deg"][k]
                                                      for k in KNEES])),
                     "knee_exo_nm": float(np.mean([m["rms_exo_torque_nm"][k] for k in KNEES]))})
    return rows


def per_cycle(run) -> pd.Series:
    """The right knee's RMS tracking error (deg) per gait cycle of the right leg."""
    ticks = run.ticks
    return ticks.groupby("cycle_right")["err_right_knee"].apply(
        lambda e: float(np.sqrt(np.mean(e**2))))


def main() -> pd.DataFrame:
    """Build and step the diagrams, run both patients, tabulate and plot the knees."""
    bundled = hapc_drake.load(SCENARIO)
    knee = build_and_step(bundled)
    print(f"the wired diagram ran 2 s: right knee at {np.rad2deg(knee):.1f}°")
    runs = {"bundled": hapc_drake.run(bundled), "own": hapc_drake.run(own_patient(bundled))}
    for label, run in runs.items():
        run.write(OUT / label, animation=False, force=True)
    table = pd.DataFrame([r for label, run in runs.items() for r in knee_rows(label, run)])
    table.to_csv(OUT / "own_behaviour.csv", index=False)

    fig, axes = plt.subplots(1, 3, figsize=(14, 4), layout="constrained")
    width = 0.38
    for j, (label, part) in enumerate(table.groupby("patient", sort=False)):
        x = part.stretch.to_numpy() + (j - 0.5) * width
        axes[0].bar(x, part.knee_error_deg, width, label=label)
        axes[1].bar(x, part.knee_exo_nm, width, label=label)
        cycles = per_cycle(runs[label])
        axes[2].plot(cycles.index, cycles.to_numpy(), marker=".", label=label)
    names = [" / ".join(p.behaviour) for _, p in table.groupby("stretch")]
    for ax in axes[:2]:
        ax.set_xticks([1, 2], names)
    axes[0].set(ylabel="knees' RMS tracking error (deg)")
    axes[1].set(ylabel="knees' RMS exo torque (N·m)")
    axes[2].set(xlabel="right leg's gait cycle (as the controller counts them)",
                ylabel="right knee's RMS error per cycle (deg)")
    axes[0].legend(title="patient")
    fig.suptitle(f"{SCENARIO}: the bundled high-error patient against one with a "
                 f"{-KNEE_SWING_DEG:g}° knee-flexion deficit in swing")
    fig.savefig(OUT / "own_behaviour.png", dpi=110)
    return table


if __name__ == "__main__":
    print(main().to_string(index=False))
