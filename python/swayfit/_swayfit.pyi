"""Type stubs of the Rust extension (the functions ``swayfit`` wraps)."""

from typing import List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class SwayfitError(Exception):
    """A refusal: ``code`` as the service's problem type names it
    (``not-a-number``, ``invalid-options``…), ``detail``, and ``line``,
    ``column`` (1-based, in the recording) and ``field`` (``options.rate``…)
    where they apply."""

    code: str
    detail: str
    line: Optional[int]
    column: Optional[int]
    field: Optional[str]

Pairs = Sequence[Tuple[str, str]]

def option_names() -> List[str]: ...
def read(data: bytes, options: Pairs) -> Tuple[str, npt.NDArray[np.float64]]: ...
def measures(data: bytes, options: Pairs) -> str: ...
def fit(
    uploads: Sequence[Tuple[str, bytes]], options: Pairs, objects: Optional[str] = ..., threads: int = ...
) -> Tuple[str, List[str]]: ...
def fit_measures(
    target: str, options: Pairs, objects: Optional[str] = ..., threads: int = ...
) -> Tuple[str, List[str]]: ...
def expected(
    params: str,
    duration_s: float,
    protocol: str,
    segment_s: Optional[float] = ...,
    lowpass_hz: Optional[float] = ...,
    height_m: Optional[float] = ...,
    mass_kg: Optional[float] = ...,
) -> str: ...
def simulate_trace(
    params: str, duration_s: float, seed: int
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64], Optional[float]]: ...
def samples_text(
    cop_mm: npt.NDArray[np.float64], rate_hz: float, ml_mm: Optional[npt.NDArray[np.float64]] = ...
) -> bytes: ...
def batch(
    paths: Sequence[str],
    options: Pairs,
    objects: Optional[str] = ...,
    subjects: Optional[str] = ...,
    label: Optional[str] = ...,
    jobs: int = ...,
    shard: Optional[str] = ...,
) -> Tuple[str, List[str]]: ...

def compare(
    first: Sequence[str],
    second: Sequence[str],
    options: Pairs,
    objects: Optional[str] = ...,
    subjects: Optional[str] = ...,
    first_label: Optional[str] = ...,
    second_label: Optional[str] = ...,
    jobs: int = ...,
) -> Tuple[str, str, str, List[str]]: ...

def group(
    paths: Sequence[str],
    options: Pairs,
    subjects: str,
    effects: Sequence[str],
    covariates: Sequence[str],
    objects: Optional[str] = ...,
    jobs: int = ...,
) -> Tuple[str, str, List[str]]: ...

def table_columns() -> List[Tuple[str, str, Optional[str]]]: ...
