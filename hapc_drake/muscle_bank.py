"""The stimulated muscles as arrays (one entry per channel) and their shared state step:
excitation → activation dynamics → Riener fatigue. Used by the controller's estimate and by
the simulated subject's true muscles (with possibly different parameters)."""

from dataclasses import dataclass

import numpy as np

from hapc_drake.laws.activation import ActivationModel, activation_step, excitation
from hapc_drake.laws.fatigue import fitness_step, frequency_factor
from hapc_drake.laws.jit import jit
from hapc_drake.scenario import JOINT_NAMES
from hapc_drake.subject import MuscleParams, channel_side


@dataclass(frozen=True)
class MuscleBank:
    """Per-channel parameter arrays (µs, s) and mapping to joints (index into JOINT_NAMES)."""

    channels: tuple[str, ...]
    joint: np.ndarray
    direction: np.ndarray  # +1 flexor, −1 extensor
    u_thr: np.ndarray
    u_sat: np.ndarray
    cap: np.ndarray
    t_fat: np.ndarray
    t_rec: np.ndarray
    t_rise: np.ndarray
    t_fall: np.ndarray
    t_e: np.ndarray
    mu_min: np.ndarray
    beta: np.ndarray

    @classmethod
    def from_params(cls, channels: list[str], params: list[MuscleParams]) -> "MuscleBank":
        """Arrays from the subject's (or the true model's) entries for `channels`."""
        def col(name: str) -> np.ndarray:
            return np.array([getattr(p, name) for p in params], dtype=float)

        joint = [JOINT_NAMES.index(f"{channel_side(c)}_{p.joint}")
                 for c, p in zip(channels, params, strict=True)]
        return cls(
            channels=tuple(channels), joint=np.array(joint, dtype=int),
            direction=np.array([1.0 if p.direction == "flexor" else -1.0 for p in params]),
            u_thr=col("u_thr_us"), u_sat=col("u_sat_us"), cap=col("pw_cap_us"),
            t_fat=col("t_fat_s"), t_rec=col("t_rec_s"), t_rise=col("t_rise_s"),
            t_fall=col("t_fall_s"), t_e=col("t_e_s"), mu_min=col("mu_min"), beta=col("beta"),
        )

    @property
    def size(self) -> int:
        """Number of channels."""
        return len(self.channels)


@jit
def muscle_states_step(a: np.ndarray, adot: np.ndarray, mu: np.ndarray, pulse_width: np.ndarray,
                       u_thr: np.ndarray, u_sat: np.ndarray, mu_min: np.ndarray,
                       t_fat: np.ndarray, t_rec: np.ndarray, rho: np.ndarray, dt: float,
                       coef: np.ndarray) -> None:
    """[a, ȧ, μ] of every channel advanced in place by dt with `pulse_width` held (fatigue
    uses the activation at the start of the step)."""
    for m in range(a.shape[0]):
        e = excitation(pulse_width[m], u_thr[m], u_sat[m])
        mu[m] = fitness_step(mu[m], a[m], mu_min[m], t_fat[m], t_rec[m], rho[m], dt)
        a[m], adot[m] = activation_step(a[m], adot[m], e, coef[m])


class MuscleStateModel:
    """The per-channel constants `muscle_states_step` needs for a period dt: the frequency
    factor ρ and the activation step coefficients (the bank holds the rest)."""

    def __init__(self, bank: MuscleBank, dt: float, stim_frequency_hz: float):
        self.bank = bank
        self.dt = dt
        self.rho = np.atleast_1d(frequency_factor(stim_frequency_hz, bank.beta))
        self.coef = ActivationModel(bank.t_rise, bank.t_fall, bank.t_e, dt).coef
