"""Estimator core: the method of paper Section 5 in plain Python (no ROS in here).

Modules
-------
decoder
    60-2 crank wheel + cam: the state machine of gap search, tooth counting,
    cam phase and faults (:class:`CrankDecoder`), and its batch form.
edge_checks, cam_phase
    The decoder's tests: input validation, tooth period and gap; cam edge placing.
crank_state
    What the decoder reports (confirmed points, per block), and the crank
    angle and speed at any time from the points (local cubic, extrapolation).
tooth_learning
    Tooth-pitch errors learned during fuel cut (inertia pattern subtracted,
    compression ripple regressed on 1/w^2), stored as a YAML table.
harmonics
    Engine-order amplitude and phase of the crank speed in the angle domain,
    once per firing event, with quality.
gain_map
    Complex gain from the speed harmonic to the chassis-force harmonic,
    YAML file, bilinear interpolation.
estimator
    :class:`Estimator`, the streaming composition of the above.
settings, errors
    :class:`EstimatorSettings` and the error root :class:`EstimatorError`.
"""

from acm_estimator.core.decoder import (
    FAULT_KINDS,
    CrankDecoder,
    CrankPoints,
    CrankState,
    DecodedBlock,
    DecodedTrack,
    Status,
    decode_edges,
)
from acm_estimator.core.errors import (
    EstimatorError,
    EstimatorSettingsError,
    GainMapError,
    LearningError,
    ToothTableError,
)
from acm_estimator.core.estimator import EdgeBlock, Estimator, HarmonicResult, run_estimator
from acm_estimator.core.gain_map import (
    GainLookup,
    GainMap,
    load_gain_map,
    make_gain_map,
    save_gain_map,
)
from acm_estimator.core.harmonics import (
    HarmonicAnalyzer,
    HarmonicEstimate,
    WindowFit,
    analyse_points,
    fit_window,
)
from acm_estimator.core.settings import EstimatorSettings
from acm_estimator.core.tooth_learning import (
    EngineGeometry,
    ToothErrorLearner,
    ToothTable,
    inertia_angle_pattern,
    inertia_speed_ripple,
    load_tooth_table,
    save_tooth_table,
)

__all__ = [
    'FAULT_KINDS',
    'CrankDecoder',
    'CrankPoints',
    'CrankState',
    'DecodedBlock',
    'DecodedTrack',
    'EdgeBlock',
    'EngineGeometry',
    'Estimator',
    'EstimatorError',
    'EstimatorSettings',
    'EstimatorSettingsError',
    'GainLookup',
    'GainMap',
    'GainMapError',
    'HarmonicAnalyzer',
    'HarmonicEstimate',
    'HarmonicResult',
    'LearningError',
    'Status',
    'ToothErrorLearner',
    'ToothTable',
    'ToothTableError',
    'WindowFit',
    'analyse_points',
    'decode_edges',
    'fit_window',
    'inertia_angle_pattern',
    'inertia_speed_ripple',
    'load_gain_map',
    'load_tooth_table',
    'make_gain_map',
    'run_estimator',
    'save_gain_map',
    'save_tooth_table',
]
