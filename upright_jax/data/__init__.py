"""Shape data: the procedural library, scans, loaders for real collections, one cached format."""

from .dataset import (  # noqa: F401
    SPLITS,
    DatasetError,
    ShapeDataset,
    concat,
    load_dataset,
    normalize_cloud,
    resample,
    save_dataset,
    split_by_name,
)
