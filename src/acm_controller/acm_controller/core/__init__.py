"""The controller's method, numbers in and numbers out (no ROS in here).

Modules
-------
force
    Anti-vibration force phasors through T_yc (Eq. 24) and the predicted
    runner motion; time-domain synthesis over a command window.
shaping
    Coil current shaping: ``shaped`` (Eqs. 17-18 generalised), ``naive``,
    ``bias``; I_max and magnetic-stiffness limits.
drive
    Coil electrics pre-compensation within the supply (smooth splits, voltage
    feed-forward, fundamental correction) and the voltage-limited evaluation.
supervisor
    Enable, ramps and the estimate watchdog.
controller
    :class:`Controller` and :class:`ControllerSettings`: estimates in,
    :class:`CommandWindow` out.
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
