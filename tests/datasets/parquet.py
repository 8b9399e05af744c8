"""A written LeRobot dataset's frames as its parquet files store them (no LeRobot decoding)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


def parquet_table(root: Path) -> pd.DataFrame:
    """Every frame of the dataset at ``root``, read from its parquet files in order."""
    files = sorted((root / "data").rglob("*.parquet"))
    return pd.concat([pd.read_parquet(p) for p in files], ignore_index=True)


def column(df: pd.DataFrame, key: str) -> np.ndarray:
    """One feature of a frames table as a float64 array, one row a frame."""
    return np.stack(df[key].to_numpy()).astype(np.float64)
