"""flexwing.io: results in HDF5 (``save_result``, ``load_result``), ParaView files
(``flexwing.io.vtk``) and the ``--out DIR`` writer of the CLI (``write_outputs``)."""

from flexwing.io.outputs import write_outputs
from flexwing.io.results import (
    ResultFileError,
    load_aircraft,
    load_parameters,
    load_result,
    read_metadata,
    save_result,
)

__all__ = [
    "ResultFileError",
    "load_aircraft",
    "load_parameters",
    "load_result",
    "read_metadata",
    "save_result",
    "write_outputs",
]
