"""Exception hierarchy of the readout core.

Every error the core raises on purpose derives from :class:`S2LError`, so a node can catch one
type and report it; the subclasses tell *what kind* of fix is needed (repair the data, change a
parameter, retrain or regenerate the model file). Data/config errors also derive from
``ValueError`` so generic callers that expect ``ValueError`` for bad input still work.
"""

from __future__ import annotations


class S2LError(Exception):
    """Base class of all deliberate errors raised by ``s2l_inference.core``."""


class S2LDataError(S2LError, ValueError):
    """The samples, shapes, channels or labels given to the core are unusable."""


class WindowError(S2LDataError):
    """A requested observation window does not fit inside the recorded trial."""


class InsufficientDataError(S2LDataError):
    """Too few trials (overall or per class) for the requested fit or protocol."""


class LabelError(S2LDataError):
    """A label is not defined by the target scheme (or a candidate set is invalid)."""


class S2LConfigError(S2LError, ValueError):
    """A parameter or a target-definition file is invalid."""


class NotFittedError(S2LError, RuntimeError):
    """A readout was used before ``fit`` (or ``load``)."""


class ModelFileError(S2LError):
    """A model file cannot be read: missing, not a model file, corrupt or tampered with."""


class ModelVersionError(ModelFileError):
    """A model file was written in a format version this library does not read."""


class ModelCompatibilityError(ModelFileError):
    """A (valid) model does not match the data stream it is applied to."""


__all__ = [
    "S2LError",
    "S2LDataError",
    "WindowError",
    "InsufficientDataError",
    "LabelError",
    "S2LConfigError",
    "NotFittedError",
    "ModelFileError",
    "ModelVersionError",
    "ModelCompatibilityError",
]
