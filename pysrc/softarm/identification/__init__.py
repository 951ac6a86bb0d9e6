"""Identification of the plant's parameters from logs (docs/identification.md).

- :mod:`~softarm.identification.logs`: read and check time-series logs;
- :mod:`~softarm.identification.simulate`: eq. (1) with parameter sensitivities (compiled CasADi);
- :mod:`~softarm.identification.fit`: global stage, least squares, covariance;
- :mod:`~softarm.identification.normalisation`: the equivalent family and its normalisation;
- :mod:`~softarm.identification.params_file`: ``identified.toml`` in and out;
- :mod:`~softarm.identification.ssp`: SSP 1.0 ``.ssv`` parameter sets;
- :mod:`~softarm.identification.report`: warnings and plots;
- :mod:`~softarm.identification.cli`: ``scripts/identify.py``.
"""

__all__ = ["cli", "fit", "logs", "normalisation", "params_file", "report", "simulate", "ssp", "synthetic"]
