"""Nominal models: the protocol (`NominalModel`, `CompiledNominal`), closed form and Pinocchio."""

from delta_arc.dynamics.nominal.base import (
    CompiledNominal,
    DynamicsTerms,
    NominalModel,
    kappa0_estimates,
)
from delta_arc.dynamics.nominal.lumped import LumpedNominal
from delta_arc.dynamics.nominal.pinocchio import (
    ConfigurationMap,
    DeltaPinocchioNominal,
    PinocchioNominal,
)

__all__ = [
    "CompiledNominal",
    "ConfigurationMap",
    "DeltaPinocchioNominal",
    "DynamicsTerms",
    "LumpedNominal",
    "NominalModel",
    "PinocchioNominal",
    "kappa0_estimates",
]
