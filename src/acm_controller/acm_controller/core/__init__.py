"""The controller's method, numbers in and numbers out (no ROS in here).

Modules
-------
force
    Anti-vibration force phasors through T_yc (Eq. 24) and the predicted
    runner motion; time-domain synthesis over a command window.
shaping
    Coil current shaping: ``shaped`` (Eqs. 17-18 generalised), ``naive``,
    ``bias``; I_max and magnetic-stiffness limits.
coil_electrics
    A coil's voltage for a planned current over a sample step, and the
    fastest current a voltage limit allows.
drive
    Coil electrics pre-compensation within the supply for the current drives
    (smooth splits, voltage feed-forward, fundamental correction).
flux_drive
    The flux drive (the default): coil flux linkages with a smooth hand-over,
    within the supply, I_max and the runner travel.
runner_sense
    The runner sensed from the amplifier's own coil voltages and currents.
supervisor
    Enable, ramps and the estimate watchdog.
controller_settings
    :class:`ControllerSettings`, the controller node's parameters.
command
    :class:`Estimate` in, :class:`CommandWindow` out, and their helpers.
command_core
    :class:`~acm_controller.core.command_core.CommandCore`, what both
    controllers share (parameters, supervisor, sensing, designs, settings changes).
controller
    :class:`Controller`: estimates in, :class:`CommandWindow` out.
fxlms
    The filtered-x LMS full-sensor peer (load-cell error, crank reference).
"""

from acm_controller.core.controller import (
    CommandWindow,
    Controller,
    ControllerSettings,
    Estimate,
)
from acm_controller.core.errors import ControllerError, InputError
from acm_controller.core.fxlms import FxlmsController, FxlmsSettings

__all__ = [
    'CommandWindow',
    'Controller',
    'ControllerError',
    'ControllerSettings',
    'Estimate',
    'FxlmsController',
    'FxlmsSettings',
    'InputError',
]
