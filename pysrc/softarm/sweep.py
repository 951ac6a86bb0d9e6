"""Studies from Python (a notebook, with your own Dask ``Client``)::

    from distributed import Client
    from softarm.sweep import load_study, run_study

    table = run_study("examples/studies/figure5_mismatch.toml", client=Client("tcp://host:8786"))
    table.to_pandas()

See :mod:`softarm.experiments.sweep` and docs/sweeps.md.
"""

from softarm.experiments.results_table import StudyTable
from softarm.experiments.study import Study, StudyError
from softarm.experiments.study_file import load_study, parse_study
from softarm.experiments.sweep import rerun, run_study

__all__ = ["Study", "StudyError", "StudyTable", "load_study", "parse_study", "rerun", "run_study"]
