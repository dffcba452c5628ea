"""RehaMove3Stimulator: the RehaMove3 as a Drake LeafSystem with the station's FES ports. At the
stimulation frequency it sends one biphasic, charge-balanced low-level pulse per channel whose
width the controller asks for, through the safety limits; before every controller tick it
reads the acknowledgements (what was delivered, electrode errors, transport trouble)."""

from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import LeafSystem

from hapc_drake import ceilings
from hapc_drake.rig.devices.rehamove3 import EventKind, RehaMove3
from hapc_drake.rig.drivers.timing import ACT_DELAY_S, sense_offset
from hapc_drake.rig.safety import (
    NON_FINITE,
    RM3_LL_MAX_POINT_US,
    TRANSPORT_ERROR,
    safe_current_ma,
    safe_pulse_widths,
)
from hapc_drake.rig.supervisor import RigSupervisor

# Events that mean the link to the stimulator cannot be trusted: stop everything.
LINK_FAULTS = {EventKind.TRANSFER_ERROR, EventKind.PARAMETER_ERROR,
               EventKind.STIMULATION_TIMEOUT, EventKind.NOT_INITIALISED,
               EventKind.UNKNOWN_COMMAND, EventKind.DEVICE_ERROR, EventKind.ACK_TIMEOUT,
               EventKind.BUFFER_FULL, EventKind.DECODE_ERROR, EventKind.TRANSPORT_ERROR}


class RehaMove3Stimulator(LeafSystem):
    """Input fes.pulse_width (µs per scenario channel); state output fes.delivered (µs: the
    width acknowledged in the latest stimulation period, 0 if none).

    `device_channel[i]` is the RehaMove3 channel of scenario channel i; `cap_us` the subject's
    pulse-width caps; `ramp(t)` scales the widths at the start (0 → 1); `data_age()` is the
    age (s, None: none yet) of the exo reading the widths are computed from: older than the
    supervisor's limit, no pulse goes out."""

    def __init__(self, client: RehaMove3, supervisor: RigSupervisor, *, period_s: float,
                 frequency_hz: float, device_channel: list[int], cap_us: np.ndarray,
                 current_ma: float, current_cap_ma: float, ramp,
                 data_age: Callable[[], float | None]):
        super().__init__()
        k = len(device_channel)
        self.client, self._supervisor, self._ramp = client, supervisor, ramp
        self._data_age = data_age  # age (s) of the exo reading the widths are computed from
        self._device_channel = list(device_channel)
        self._scenario_channel = {d: i for i, d in enumerate(device_channel)}
        # The last line of defence: the package's ceilings, whatever the files said.
        self._current = safe_current_ma(current_ma, min(current_cap_ma, ceilings.CURRENT_MA))
        self._cap = np.minimum(np.asarray(cap_us, dtype=float),
                               ceilings.widest_pulse_us(max(self._current, 1e-9)))
        self._widths = [0.0] * 4
        self.pulses_sent = 0
        self._command = self.DeclareVectorInputPort("fes.pulse_width", k)
        self._delivered = self.DeclareDiscreteState(np.zeros(k))
        self._acked = np.zeros(k)  # widths acknowledged in the current stimulation period
        self._last = np.zeros(k)  # ... and in the period before
        self.DeclareStateOutputPort("fes.delivered", self._delivered)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, sense_offset(period_s), self._sense)
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / frequency_hz, ACT_DELAY_S, self._pulse)

    def _sense(self, context, discrete_state) -> None:
        result = self.client.poll()
        for device, width in result.delivered_width_us.items():
            channel = self._scenario_channel.get(device)
            if channel is not None:
                self._acked[channel] = width
        for event in result.events:
            if event.kind is EventKind.ELECTRODE_ERROR and event.channel in self._scenario_channel:
                self._supervisor.electrode_error(self._scenario_channel[event.channel],
                                                 context.get_time(), event.detail)
            elif event.kind in LINK_FAULTS:
                self._supervisor.trip(TRANSPORT_ERROR, f"RehaMove3: {event.kind.value}: "
                                      f"{event.detail}", context.get_time())
        delivered = discrete_state.get_mutable_value(self._delivered)
        delivered[:] = np.where(self._acked > 0.0, self._acked, self._last)

    def _pulse(self, context, discrete_state) -> None:
        self._last[:] = self._acked
        self._acked[:] = 0.0
        if self._supervisor.tripped:
            return  # no further pulses: the supervisor sent Ll_stop
        if not self._supervisor.fresh_enough(self._data_age(), "pulses", context.get_time()):
            return
        command = self._command.Eval(context)
        if not np.all(np.isfinite(command)):
            self._supervisor.trip(NON_FINITE, f"non-finite fes.pulse_width command {command}",
                                  context.get_time())
            return
        widths = safe_pulse_widths(command, self._cap, RM3_LL_MAX_POINT_US,
                                   self._supervisor.channel_enabled, self._ramp(context.get_time()))
        device_widths = self._widths
        for i, d in enumerate(self._device_channel):
            device_widths[d] = widths[i]
        try:
            self.pulses_sent += len(self.client.send_pulses(device_widths, self._current))
        except Exception as err:  # a dead port or a refused pulse: safe state, no crash
            self._supervisor.trip(TRANSPORT_ERROR, f"RehaMove3: {err}", context.get_time())
