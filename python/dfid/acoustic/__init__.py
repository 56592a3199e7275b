"""The acoustic experiment of thesis chapter 7: targets, path-by-path identification, and the
two loop architectures of 7.2.3, on any rig (the simulated :class:`dfid.daq.AcousticRoom` or
a real DAQ backend).

- :func:`ground_truth` and :func:`record_target`: the sine and speech targets, recorded
  through the room from known speaker inputs (Table 7.1).
- :func:`identify_paths`: one speaker at a time, every microphone recorded, a linear chirp
  (Fig 7.8), LMS or least squares into an FIR bank, H1 and coherence as a check (D.1).
- :func:`model_in_the_loop`: the method iterates against the model and every drive is played
  on the rig for validation (the thesis's speech experiments; EB's first sequence).
- :func:`measured_in_the_loop`: each measurement is aligned to the model's prediction of the
  drive it answers and drives the update (the thesis's sine experiments).
"""

from ..daq.room import CONFIGURATIONS
from .loops import AlignedRig, LoopResult, measured_in_the_loop, model_in_the_loop
from .paths import PathIdentification, identify_paths
from .targets import BAND, FS, SAMPLES, ground_truth, record_target, speech

__all__ = [
    "BAND",
    "CONFIGURATIONS",
    "FS",
    "SAMPLES",
    "AlignedRig",
    "LoopResult",
    "PathIdentification",
    "ground_truth",
    "identify_paths",
    "measured_in_the_loop",
    "model_in_the_loop",
    "record_target",
    "speech",
]
