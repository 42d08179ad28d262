"""manus: real-time musculoskeletal simulation of the human hand and forearm, from Python.

The muscle forces, activations and fibre strains of every frame of a hand movement, by static
optimisation over a Hill-type muscle model (Chalfoun, Younes & Ben-Ouezdou), with numpy arrays
in and out. Units are SI: angles in radians, torques in N m, forces in N, lengths in m.

    import manus
    model = manus.Model.default()                  # hand38: 24 DoF, 38 muscles
    result = manus.simulate(model, "open-close")   # a built-in movement
    result.activations                             # (frames, muscles)
    result.write("out/")                           # the files `manus simulate` writes

`manus.Simulator(model).step(q, qd, qdd)` computes one frame for a real-time loop (without the
GIL); `manus.transfer` simulates a tendon transfer; `manus.emg_activations` turns a surface-EMG
recording into activations; `manus.batch` runs studies of many jobs on Dask. Errors are
`ValueError` for bad input (a wrong shape, an unknown name, NaN) and `OSError` for files that
cannot be read or written.
"""

from . import batch
from ._manus import (
    Frame,
    Model,
    SimulationResult,
    Simulator,
    TransferStudy,
    __version__,
    builtin_models,
    builtin_motions,
    emg_activations,
    simulate,
    transfer,
    transfer_presets,
)

__all__ = [
    "Frame",
    "Model",
    "SimulationResult",
    "Simulator",
    "TransferStudy",
    "__version__",
    "batch",
    "builtin_models",
    "builtin_motions",
    "emg_activations",
    "simulate",
    "transfer",
    "transfer_presets",
]
