"""Physical parameters of the ACM (paper Tables 2 and 3) as frozen dataclasses.

The numbers live in YAML data files shipped with the package
(``acm_model/data/mount_table2.yaml`` and ``actuator_table3.yaml``); users
pass their own files with the same keys to model another mount.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from acm_model.errors import ParameterError

__all__ = [
    'ActuatorParams',
    'MountParams',
    'default_actuator_file',
    'default_mount_file',
    'load_actuator_params',
    'load_mount_params',
    'load_yaml_section',
]


@dataclass(frozen=True)
class MountParams:
    """Lumped hydraulic-mount parameters of paper Fig. 5 / Table 2 (SI units).

    Attributes
    ----------
    main_stiffness_n_per_m : float
        K_r, main rubber stiffness [N/m].
    volumetric_compliance_m5_per_n : float
        C_b, volumetric compliance of the upper chamber walls [m^5/N].
    actuator_stiffness_n_per_m : float
        K_c, actuator spring [N/m].
    bulge_stiffness_n_per_m : float
        K_t, diaphragm bulge stiffness per track displacement [N/m].
    piston_area_m2, decoupler_area_m2, track_area_m2 : float
        A_e, A_c, A_t [m^2].
    track_fluid_mass_kg, runner_mass_kg : float
        m_t, m_c [kg].
    track_damping_n_s_per_m, actuator_damping_n_s_per_m : float
        R_t, R_c [N s/m].
    fluid_density_kg_per_m3, height_m, diameter_m : float
        Descriptive, not used by the lumped model.
    """

    main_stiffness_n_per_m: float
    volumetric_compliance_m5_per_n: float
    actuator_stiffness_n_per_m: float
    bulge_stiffness_n_per_m: float
    piston_area_m2: float
    decoupler_area_m2: float
    track_area_m2: float
    track_fluid_mass_kg: float
    runner_mass_kg: float
    track_damping_n_s_per_m: float
    actuator_damping_n_s_per_m: float
    fluid_density_kg_per_m3: float
    height_m: float
    diameter_m: float

    def scaled(self, **factors: float) -> MountParams:
        """Return a copy with named parameters multiplied by factors.

        ``params.scaled(main_stiffness_n_per_m=1.1)`` gives a mount 10 % stiffer,
        as used for plant-model mismatch studies.
        """
        changes = {}
        for name, factor in factors.items():
            if not hasattr(self, name):
                raise ParameterError(f'unknown mount parameter {name!r}')
            changes[name] = getattr(self, name) * float(factor)
        out = dataclasses.replace(self, **changes)
        _check_positive(out, 'scaled mount parameters')
        return out


@dataclass(frozen=True)
class ActuatorParams:
    """Two-coil Maxwell actuator parameters of paper Table 3 (SI units).

    Attributes
    ----------
    permeability_h_per_m : float
        mu_0 [H/m].
    coil_turns : float
        N, turns per coil [1].
    max_current_a : float
        I_max [A]; no command may exceed it.
    pole_area_m2 : float
        A_p [m^2].
    nominal_gap_m : float
        g_0 [m], air gap of each coil with the runner centred.
    measured_inductance_h : float
        Table 3's measured coil inductance, 10 mH [H]: a small-signal figure
        (eddy currents in solid iron lower it at the measuring frequency),
        kept for reference. The coil model does not use it: its inductance
        follows from the force law (:attr:`coil_inductance_h`).
    coil_resistance_ohm : float
        R [ohm].
    min_gap_m : float
        Smallest air gap the end stops allow [m]; the runner travel is
        +-(g_0 - min_gap_m).
    """

    permeability_h_per_m: float
    coil_turns: float
    max_current_a: float
    pole_area_m2: float
    nominal_gap_m: float
    measured_inductance_h: float
    coil_resistance_ohm: float
    min_gap_m: float

    @property
    def force_constant_n_m2_per_a2(self) -> float:
        """k_m = mu_0 N^2 A_p / 4 [N m^2/A^2], so that f = k_m I^2 / g^2 (Eq. 13)."""
        return self.permeability_h_per_m * self.coil_turns**2 * self.pole_area_m2 / 4.0

    @property
    def flux_constant_h_m(self) -> float:
        """Lambda = 2 k_m = mu_0 N^2 A_p / 2 [H m]: the coil's flux linkage is Lambda i / g.

        The one constant of the energy-consistent coil (:mod:`acm_model.actuator`):
        the co-energy ``Lambda i^2 / (2 g)`` gives the force ``Lambda i^2 / (2 g^2)``
        = Eq. 13, and the inductance ``Lambda / g`` = Eq. 26's.
        """
        return 2.0 * self.force_constant_n_m2_per_a2

    @property
    def coil_inductance_h(self) -> float:
        """Inductance at the nominal gap, ``Lambda / g_0`` [H] (17.96 mH for Table 3)."""
        return self.flux_constant_h_m / self.nominal_gap_m

    @property
    def travel_m(self) -> float:
        """Largest runner displacement from centre before an end stop [m]."""
        return self.nominal_gap_m - self.min_gap_m


def default_mount_file() -> Path:
    """Path of the shipped Table 2 parameter file."""
    return Path(str(resources.files('acm_model') / 'data' / 'mount_table2.yaml'))


def default_actuator_file() -> Path:
    """Path of the shipped Table 3 parameter file."""
    return Path(str(resources.files('acm_model') / 'data' / 'actuator_table3.yaml'))


def load_yaml_section(
    path: str | Path, section: str, *, error: type[Exception] = ParameterError
) -> dict[str, Any]:
    """Read one top-level mapping of a YAML file, with one-line errors.

    Parameters
    ----------
    path : str or Path
        The YAML file.
    section : str
        Name of the top-level key whose mapping is returned.
    error : exception type, optional
        What to raise (a package's own error root); default ParameterError.

    Raises
    ------
    error
        When the file is missing, is not text, is not YAML, or lacks the section; the
        message is one line that starts with the file name.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise error(f'{path}: file not found') from None
    except UnicodeDecodeError as exc:
        raise error(
            f'{path}: not a YAML text file (byte 0x{exc.object[exc.start]:02x} at '
            f'offset {exc.start} is not UTF-8)'
        ) from None
    except OSError as exc:
        raise error(f'{path}: cannot read ({exc.strerror})') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0] if str(exc) else 'syntax error'
        raise error(f'{path}: not valid YAML ({first})') from None
    if not isinstance(data, dict) or not isinstance(data.get(section), dict):
        raise error(f'{path}: expected a top-level mapping {section!r}')
    return data[section]


def _from_mapping(cls: type, mapping: dict[str, Any], origin: str) -> Any:
    names = [f.name for f in dataclasses.fields(cls)]
    missing = [n for n in names if n not in mapping]
    if missing:
        raise ParameterError(f'{origin}: missing key {missing[0]!r}')
    unknown = sorted(set(mapping) - set(names))
    if unknown:
        raise ParameterError(f'{origin}: unknown key {unknown[0]!r}')
    values = {}
    for name in names:
        raw = mapping[name]
        if isinstance(raw, bool):
            raise ParameterError(f'{origin}: {name} must be a number, got {raw!r}')
        try:
            value = float(raw)
        except (TypeError, ValueError):
            raise ParameterError(f'{origin}: {name} must be a number, got {raw!r}') from None
        values[name] = value
    obj = cls(**values)
    _check_positive(obj, origin)
    return obj


def _check_positive(obj: Any, origin: str) -> None:
    for field in dataclasses.fields(obj):
        value = getattr(obj, field.name)
        if not math.isfinite(value) or value <= 0.0:
            raise ParameterError(f'{origin}: {field.name} must be finite and > 0, got {value!r}')


def load_mount_params(path: str | Path | None = None) -> MountParams:
    """Load mount parameters (Table 2 layout) from ``path`` or the shipped file."""
    path = Path(path) if path is not None else default_mount_file()
    return _from_mapping(MountParams, load_yaml_section(path, 'mount'), str(path))


def load_actuator_params(path: str | Path | None = None) -> ActuatorParams:
    """Load actuator parameters (Table 3 layout) from ``path`` or the shipped file."""
    path = Path(path) if path is not None else default_actuator_file()
    section = load_yaml_section(path, 'actuator')
    if 'coil_inductance_h' in section:
        raise ParameterError(
            f'{path}: coil_inductance_h is no longer a parameter: the inductance follows from '
            'the force law (Lambda = mu_0 N^2 A_p / 2); rename it measured_inductance_h'
        )
    params = _from_mapping(ActuatorParams, section, str(path))
    if params.min_gap_m >= params.nominal_gap_m:
        raise ParameterError(
            f'{path}: min_gap_m ({params.min_gap_m!r}) must be smaller than '
            f'nominal_gap_m ({params.nominal_gap_m!r})'
        )
    return params
