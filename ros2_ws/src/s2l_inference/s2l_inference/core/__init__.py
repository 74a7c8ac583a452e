"""ROS-free readout core of shake2learn (paper "Shake to Learn", Secs. 2.3 and 3).

One implementation shared by the ROS nodes, the offline tools and external scripts::

    from s2l_inference.core import dynamic_summary, Readout, balanced_loo

Plain Python + numpy/scipy/pyyaml and the label table of ``s2l_common.labels`` (plain Python);
nothing here imports rclpy or the interfaces. See docs/readout.md.
"""

from ._version import MODEL_FORMAT_NAME, MODEL_FORMAT_VERSION, __version__
from .analysis import (
    FisherSpectrum,
    PLSResult,
    WindowSweepRow,
    fisher_area,
    log_spectrum,
    pls_projection,
    pls_raw,
    pls_summary,
    spectral_fisher_ratio,
    window_sweep,
)
from .errors import (
    InsufficientDataError,
    LabelError,
    ModelCompatibilityError,
    ModelFileError,
    ModelVersionError,
    NotFittedError,
    S2LConfigError,
    S2LDataError,
    S2LError,
    WindowError,
)
from .features import (
    SUMMARY_STATS,
    StreamLayout,
    dynamic_summary,
    fuse_raw,
    segment_lengths,
    summary_feature_names,
    summary_matrix,
)
from .model_file import read_model_file
from .readout import CONSTANT_RTOL, GRAM_RTOL, LinearParams, Readout, training_data_hash
from .targets import (
    Decoding,
    TargetScheme,
    as_scheme,
    bar_label,
    bar_scheme,
    cross_scheme,
    decode_nearest,
    load_targets,
)
from .trials import Trial, WindowSpec, window_trial, window_trials
from .validation import (
    CellAccuracy,
    Confusion,
    Fold,
    RegressionStat,
    ValidationResult,
    balanced_folds,
    balanced_loo,
    cross_validate,
    kfold,
    kfold_folds,
    label_folds,
    leave_one_out,
    loo_folds,
    train_test_by_label,
)

__all__ = [
    "__version__", "MODEL_FORMAT_NAME", "MODEL_FORMAT_VERSION",
    # data
    "Trial", "WindowSpec", "window_trial", "window_trials",
    # representations
    "dynamic_summary", "summary_matrix", "summary_feature_names", "segment_lengths", "SUMMARY_STATS",
    "fuse_raw", "StreamLayout",
    # readout
    "Readout", "LinearParams", "training_data_hash", "CONSTANT_RTOL", "GRAM_RTOL", "read_model_file",
    # targets
    "TargetScheme", "Decoding", "cross_scheme", "bar_scheme", "bar_label", "load_targets",
    "as_scheme", "decode_nearest",
    # validation
    "balanced_loo", "leave_one_out", "kfold", "train_test_by_label", "cross_validate", "Fold",
    "balanced_folds", "loo_folds", "kfold_folds", "label_folds", "ValidationResult", "Confusion",
    "RegressionStat", "CellAccuracy",
    # analyses
    "spectral_fisher_ratio", "fisher_area", "log_spectrum", "FisherSpectrum", "pls_projection",
    "pls_raw", "pls_summary", "PLSResult", "window_sweep", "WindowSweepRow",
    # errors
    "S2LError", "S2LDataError", "WindowError", "InsufficientDataError", "LabelError",
    "S2LConfigError", "NotFittedError", "ModelFileError", "ModelVersionError", "ModelCompatibilityError",
]
