"""The shipped mechanisms, mechanism files by path, and the closed forms registered as fast paths.

A mechanism is named by a shipped name (config/mechanisms/NAME.yaml) or by the path of a
file. A file may name a fast path (`fast_path:`): closed forms of the same model that the
commands use by default (`--solver closed-form`); the generic solver stays available
(`--solver generic`) and the tests hold the two to 1e-10. The pallet loader's fast path is
the project's original model: model.kinematics, model.dynamics and the grid kernel.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import os
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .solver import Mechanism
from .spec import load_spec
from ..config_files import packaged_config_path
from ..errors import MechanismFileError, ParameterError
from ..model.params import Design, MASS_NAMES, MassModel

DEFAULT_MECHANISM = 'pallet-loader'
# In the order of the structures table.
SHIPPED = ('pallet-loader', 'pallet-loader-base-drive', 'five-bar')
PALLET_LOADER = 'pallet-loader'


class Solver(str, enum.Enum):
    """Which implementation computes a command: the fast path's closed forms or the generic."""

    CLOSED_FORM = 'closed-form'
    GENERIC = 'generic'


def mechanism_file(name: str | os.PathLike[str]) -> Path:
    """Return the file of a shipped mechanism's name, or `name` itself if it is a file.

    Raises
    ------
    MechanismFileError
        If `name` is neither.
    """
    text = os.fspath(name)
    if text in SHIPPED:
        return packaged_config_path(f'mechanisms/{text}.yaml')
    path = Path(text)
    if path.is_file():
        return path
    raise MechanismFileError(f'unknown mechanism {text!r}: give a shipped one '
                             f'({", ".join(SHIPPED)}) or the path of a mechanism file')


_LOADED: dict[tuple[str, float], Mechanism] = {}


def load_mechanism(name: str | os.PathLike[str] = DEFAULT_MECHANISM) -> Mechanism:
    """Return the Mechanism (solver) of a shipped name or a file, loaded once per version."""
    path = mechanism_file(name).resolve()
    key = (str(path), path.stat().st_mtime)
    if key not in _LOADED:
        _LOADED[key] = Mechanism(load_spec(path))
    return _LOADED[key]


def resolve_solver(mechanism: Mechanism, solver: Solver | str | None) -> Solver:
    """Return the solver in force: the fast path's by default, generic where there is none.

    Raises
    ------
    ParameterError
        If closed forms are asked for a mechanism that registers none.
    """
    if solver is None:
        return Solver.CLOSED_FORM if has_fast_path(mechanism) else Solver.GENERIC
    solver = Solver(solver)
    if solver is Solver.CLOSED_FORM and not has_fast_path(mechanism):
        raise ParameterError(f'{mechanism.spec.name} ({Path(mechanism.spec.source).name}) has '
                             'no registered closed forms (only a shipped file has): use '
                             '--solver generic')
    return solver


def has_fast_path(mechanism: Mechanism) -> bool:
    """Whether the mechanism is a shipped one whose file names a registered fast path.

    A copy of a shipped file elsewhere may differ from the closed forms in any field, so it
    takes the generic path.
    """
    name = mechanism.spec.fast_path
    if name not in FAST_PATHS or name not in SHIPPED:
        return False
    shipped = packaged_config_path(f'mechanisms/{name}.yaml').resolve()
    return Path(mechanism.spec.source).resolve() == shipped


@dataclass(frozen=True)
class PalletLoaderFastPath:
    """The pallet loader's closed forms, seen through its mechanism file's parameters.

    The file's xi is [L1 L2 L3 l alpha] and its constants r1 r2 rho M Mmot, the model's
    Design and MassModel (the report's inertia reading, which the file declares).
    """

    def design(self, xi: Any) -> Design:
        """Return the Design of a file's xi."""
        return Design.from_xi(xi)

    def mass_model(self, constants: Mapping[str, float], gravity: float) -> MassModel:
        """Return the MassModel of the file's constants."""
        return MassModel.from_mu([constants[name] for name in MASS_NAMES], gravity=gravity)

    def constants_of(self, mass: MassModel) -> dict[str, float]:
        """Return the file's constants of a MassModel (its report reading)."""
        if mass.inertia.value != 'report':
            raise ParameterError("the pallet-loader file declares the report's inertia "
                                 'reading (eq. 12 as printed): use --solver closed-form for '
                                 'the physical one')
        return dict(zip(MASS_NAMES, np.asarray(mass.mu).tolist()))


FAST_PATHS = {PALLET_LOADER: PalletLoaderFastPath()}
