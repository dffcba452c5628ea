"""The hip and knee end stops of the continuous plant (a continuous MultibodyPlant does not
enforce joint limits), at tick resolution, as a Diagram of Drake primitives (C++: nothing of
it runs in Python per tick)."""

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, Multiplexer, Saturation, ZeroOrderHold

DAMPING_HORIZON = 1.5  # ticks: the velocity gain of the deadbeat stop (see make_joint_stops)


def make_joint_stops(lower: np.ndarray, upper: np.ndarray, inertia_lower: np.ndarray,
                     inertia_upper: np.ndarray, period_s: float) -> Diagram:
    """Input `joint.state` [q (rad), q̇ (rad/s)]; output `torque` (N·m per joint), sampled at
    every tick and held over it. For each limit, with I the joint's apparent inertia at that
    limit:

        p = q + 1.5·dt·q̇        (where the joint is heading)
        τ = (I/dt²)·max(0, lower − p)     at the lower limit
        τ = −(I/dt²)·max(0, p − upper)    at the upper

    i.e. zero while p stays inside the range, otherwise a spring-damper on the limit with
    stiffness I/dt² and damping 1.5·I/dt. These gains make the sampled joint deadbeat: held by
    a constant torque over each tick (a zero-order hold), a joint that reaches its limit comes
    to rest on it within two ticks instead of bouncing (an inertia taken smaller than the true
    one only slows this; one taken a third larger would make it unstable); a steady torque u
    pushing it into the limit holds it u·dt²/I past. The stop only ever pushes away from the
    limit. Inertias in kg·m² (torque per unit acceleration of that joint, the others free)."""
    n = len(lower)
    inertia = np.concatenate([inertia_lower, inertia_upper]).astype(float)
    gain = inertia / period_s**2
    eye = np.eye(n)
    builder = DiagramBuilder()
    # p at the lower limits then at the upper ones (2n), from [q, q̇]
    predict = builder.AddNamedSystem("predict", MatrixGain(np.vstack([
        np.hstack([eye, DAMPING_HORIZON * period_s * eye]),
        np.hstack([eye, DAMPING_HORIZON * period_s * eye])])))
    inf = np.full(n, np.inf)
    clamp = builder.AddNamedSystem("clamp", Saturation(
        np.concatenate([np.asarray(lower, float), -inf]),
        np.concatenate([inf, np.asarray(upper, float)])))
    both = builder.AddNamedSystem("clamped_and_predicted", Multiplexer([2 * n, 2 * n]))
    # τ = K_lower·(max(p, lower) − p) + K_upper·(min(p, upper) − p)
    spread = np.hstack([eye, eye])
    torque = builder.AddNamedSystem("torque", MatrixGain(
        np.hstack([spread @ np.diag(gain), -spread @ np.diag(gain)])))
    hold = builder.AddNamedSystem("hold", ZeroOrderHold(period_s, n))
    builder.Connect(predict.get_output_port(), clamp.get_input_port())
    builder.Connect(clamp.get_output_port(), both.get_input_port(0))
    builder.Connect(predict.get_output_port(), both.get_input_port(1))
    builder.Connect(both.get_output_port(), torque.get_input_port())
    builder.Connect(torque.get_output_port(), hold.get_input_port())
    builder.ExportInput(predict.get_input_port(), "joint.state")
    builder.ExportOutput(hold.get_output_port(), "torque")
    return builder.Build()
