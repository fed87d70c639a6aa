"""Sampling-based discovery and parameterisation of controllers (thesis section 4.2).

`run_search(spec)` samples a controller's exposed parameters, keeps what meets the objective in
an on-disk archive and interpolates the archive into a `ParameterisedController`. Rollouts run
in worker processes (ProcessPoolExecutor) or on a Dask cluster; the result is the same for a
seed. Imports node_tree, mujoco, numpy and the stdlib; dask only lazily, in executors.py.
"""

from .archive import Archive, ArchiveInUseError, RolloutRecord
from .rbf import ParameterisedController, interpolate
from .sampler import Progress, SearchCancelled, SearchResult, run_search
from .spec import SearchSpec, load_spec, spec_from_dict

__all__ = ["Archive", "ArchiveInUseError", "ParameterisedController", "Progress", "RolloutRecord",
           "SearchCancelled", "SearchResult", "SearchSpec", "interpolate", "load_spec",
           "run_search", "spec_from_dict"]
