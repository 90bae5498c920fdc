"""gebeam: nonlinear dynamics of very flexible beams (Simo's geometrically exact rod).

>>> import gebeam as gb
>>> sec = gb.Section(EA=1e4, GA1=1e4, GA2=1e4, EI1=500, EI2=500, GJ=500, rhoA=1.0, rhoI=(10, 10, 20))
>>> beam = gb.Line("beam", start=(0, 0, 0), end=(10, 0, 0), n_elements=5, order=2, section=sec)
>>> model = gb.Model(beams=[beam], supports=[gb.Clamped("beam.start")],
...                  loads=[gb.PointLoad("beam.end", force=(0, -1.0, 0), amplitude=gb.Ramp(t1=1.0))])
>>> res = gb.solve_dynamic(model, t_end=0.5, dt=0.1)
>>> res.history("beam.end", "uy").shape
(6,)
"""

from .amplitudes import Constant, Expression, Hat, Ramp, Rectangular, Sine, Table
from .analysis import Analysis, run
from .buckling import BucklingSettings, solve_buckling
from .integrators import Newmark, Static
from .io.hdf5 import load_results  # h5py is imported only when a file is opened
from .linalg import Factorization, SystemMatrix
from .mesh import discretize
from .modal import ModalResult, solve_modal
from .modal_sweep import ModalSweep, load_sweep
from .model import (
                    Arc,
                    Clamped,
                    Damping,
                    DistributedLoad,
                    Gravity,
                    Hinge,
                    InitialVelocity,
                    Line,
                    Model,
                    NodeSet,
                    Pinned,
                    Point,
                    PointLoad,
                    PointMass,
                    Polyline,
                    PrescribedDisplacement,
                    PrescribedRotation,
                    Support,
                    Tie,
)
from .newton import NewtonSettings
from .parameter_sweep import sweep  # dask, xarray and zarr are imported only when a sweep runs
from .results import Result
from .rotating import Rotation, campbell, rotating_modes
from .section import Section
from .solver import ConvergenceError, solve_dynamic, solve_static
from .stability import PathSettings, solve_path
from .system import State, System

__version__ = "0.1.0"

__all__ = [
    "Analysis", "run", "Arc", "Clamped", "Constant", "ConvergenceError", "Damping", "DistributedLoad", "Expression",
    "Gravity",
    "Hat", "Hinge", "InitialVelocity", "Line", "Model", "Newmark", "NewtonSettings", "NodeSet",
    "Pinned", "Point", "PointLoad", "PointMass", "Tie", "Polyline", "PrescribedDisplacement", "PrescribedRotation",
    "Ramp",
    "Rectangular", "Result", "Section", "Sine", "Static", "Support", "Table", "discretize",
    "solve_dynamic", "solve_static", "solve_path", "PathSettings", "solve_buckling", "BucklingSettings",
    "load_results", "System", "State",
    "SystemMatrix", "Factorization",
    "ModalResult", "solve_modal",
    "ModalSweep", "load_sweep",
    "Rotation", "campbell", "rotating_modes",
    "sweep", "__version__",
]
