"""What the treadmill station takes from the patient's own gait: the H3 ankles' schedule over
the run (their gait phase is known in advance from their seeded cadence) and the belt speed."""

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from hapc_drake.body.plant import model_for_computations
from hapc_drake.body.treadmill import stance_foot_speed
from hapc_drake.config.scenario import LoadedScenario
from hapc_drake.controller.reference_path import default_path
from hapc_drake.sim.human_behaviour import CycleSchedule
from hapc_drake.sim.walking import walking_table

LEG_OFFSETS = (0.0, 0.5)  # the left leg half a cycle behind the right


def phase_at_ticks(schedule: CycleSchedule, period_s: float) -> np.ndarray:
    """The human's gait phase at each tick of the run, stepped as hapc_drake.sim.human does."""
    n = int(np.ceil(schedule.duration / period_s)) + 2
    phase = np.empty(n)
    p, cycle = 0.0, 0
    last = len(schedule.period) - 1
    for i in range(n):
        phase[i] = p
        p += period_s / schedule.period[cycle]
        if p >= 1.0:
            p -= 1.0
            cycle = min(cycle + 1, last)
    return phase


def ankle_trajectory(schedule: CycleSchedule, period_s: float, ankle_rows: list[int],
                     n_motors: int) -> PiecewisePolynomial:
    """The ankle motors' desired state [q, v] (motor order, rows `ankle_rows` right then left;
    the other motors are not servoed) at every tick: the walking table's ankle angle at each
    leg's phase, held linear between ticks."""
    table = walking_table()
    phase = phase_at_ticks(schedule, period_s)
    t = np.arange(len(phase)) * period_s
    x = np.zeros((2 * n_motors, len(phase)))
    for row, offset in zip(ankle_rows, LEG_OFFSETS, strict=True):
        x[row] = table.at(table.ankle, phase + offset)
        x[n_motors + row] = np.gradient(x[row], t)
    return PiecewisePolynomial.FirstOrderHold(t, x)


def belt_speed(loaded: LoadedScenario) -> float:
    """The scenario's belt speed (m/s), or the subject's own: that of their stance foot on the
    path at their mean cadence."""
    given = loaded.scenario.treadmill.belt_speed_m_s
    if given is not None:
        return given
    path, table = default_path(), walking_table()

    def right_leg(phase: float) -> tuple[float, float, float]:
        hip, knee = path.at(np.array([phase]))[0]
        return hip, knee, float(table.at(table.ankle, np.array([phase]))[0])
    plant, context = model_for_computations(loaded.subject, walking=True)
    return stance_foot_speed(plant, context, right_leg, loaded.scenario.human.cycle_period_s)
