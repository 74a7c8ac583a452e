"""Library and model-file format versions.

``__version__`` is written into every model file so a prediction can be traced to the code that
produced the weights; keep it in step with ``setup.py``. ``MODEL_FORMAT_VERSION`` changes only
when the on-disk layout changes (see docs/readout.md, "Model file"): 2 added ``model_sha256``,
the checksum over the whole metadata; 3 added the optional calibration (conformal scores and the
out-of-distribution model, metadata ``calibration``); 4 the training rows' moments and the
update lineage (metadata ``moments``, ``lineage``); version 1, 2 and 3 files are still read.
"""

__version__ = "0.1.0"
MODEL_FORMAT_NAME = "s2l-readout"
MODEL_FORMAT_VERSION = 4
