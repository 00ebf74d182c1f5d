"""swayfit in Python: fit a model of human postural control (Maurer & Peterka
2005) to centre-of-pressure sway, from files or NumPy arrays.

Every function runs swayfit's own Rust core (the one the ``swayfit`` command
line and service run), so a result's ``to_dict()`` is the JSON the command
line prints for the same file and options. Options are the command line's
and the service's, by their names: reading options (``column``, ``units``,
``rate``, ``axis``, ``protocol``, ``age``, ``vision``…) and fit options
(``method``, ``free``, ``likelihood``, ``band_hz``, ``height_m`` and
``mass_kg``…); ``option_names()`` lists them. A refusal raises
:class:`SwayfitError` with the service's problem ``code`` and, where they
apply, the ``line``, ``column`` and ``field``.

>>> import swayfit
>>> fit = swayfit.fit("tests/data/real/BDS00001.txt", height_m=1.575, mass_kg=54.2)
>>> round(fit.kp_over_mgh, 2) > 1
True
"""

from __future__ import annotations

import copy
import csv
import io
import json
import os
import warnings as _warnings
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _swayfit
from ._swayfit import SwayfitError, __version__

__all__ = [
    "SwayfitError",
    "SwayfitWarning",
    "Recording",
    "Measures",
    "Fit",
    "read",
    "measures",
    "fit",
    "expected",
    "simulate",
    "batch",
    "compare",
    "group",
    "option_names",
    "table_columns",
    "__version__",
]

Source = Union[str, "os.PathLike[str]", bytes]
Sources = Union[Source, Sequence[Source]]

# Fit options that are objects (JSON), not flat ``name=value`` options.
_OBJECT_OPTIONS = ("start", "fixed", "body")


class SwayfitWarning(UserWarning):
    """A reading warning (assumed units, resampling, filled gaps…)."""


def option_names() -> List[str]:
    """Every flat option's name, as the query string and ``swayfit fit -o`` take them."""
    return list(_swayfit.option_names())


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _options(options: Mapping[str, Any]) -> Tuple[List[Tuple[str, str]], Optional[str]]:
    """Keyword options as the core's flat pairs and its object options' JSON."""
    pairs: List[Tuple[str, str]] = []
    objects: Dict[str, Any] = {}
    for name, value in options.items():
        if value is None:
            continue
        if name in _OBJECT_OPTIONS:
            objects[name] = value
        elif isinstance(value, (list, tuple, np.ndarray)):
            pairs.append((name, ",".join(_scalar(x) for x in value)))
        else:
            pairs.append((name, _scalar(value)))
    return pairs, (json.dumps(objects) if objects else None)


def _upload(source: Source) -> Tuple[str, bytes]:
    if isinstance(source, (bytes, bytearray, memoryview)):
        return "recording", bytes(source)
    path = os.fspath(source)
    with open(path, "rb") as f:
        return os.path.basename(path), f.read()


def _uploads(
    source: Optional[Sources],
    cop_mm: Any = None,
    rate_hz: Optional[float] = None,
    ml_mm: Any = None,
) -> List[Tuple[str, bytes]]:
    """Files, bytes or NumPy samples as the uploads the core reads."""
    if cop_mm is not None:
        if source is not None:
            raise TypeError("give a source (files or bytes) or cop_mm, not both")
        if rate_hz is None:
            raise TypeError("cop_mm needs rate_hz, the sampling rate in Hz")
        arrays = cop_mm if isinstance(cop_mm, (list, tuple)) else [cop_mm]
        mls = ml_mm if isinstance(ml_mm, (list, tuple)) else [ml_mm] * len(arrays)
        out = []
        for i, (ap, ml) in enumerate(zip(arrays, mls)):
            ap = np.ascontiguousarray(ap, dtype=np.float64)
            if ap.ndim != 1:
                raise ValueError(f"cop_mm must be 1-D, got shape {ap.shape}")
            ml = None if ml is None else np.ascontiguousarray(ml, dtype=np.float64)
            name = "array" if len(arrays) == 1 else f"array {i + 1}"
            out.append((name, bytes(_swayfit.samples_text(ap, float(rate_hz), ml))))
        return out
    if source is None:
        raise TypeError("give a source (a path, bytes or a list of them) or cop_mm with rate_hz")
    if isinstance(source, (str, bytes, bytearray, memoryview, os.PathLike)):
        return [_upload(source)]
    return [_upload(s) for s in source]


def _warn(messages: Iterable[str]) -> None:
    for m in messages:
        _warnings.warn(m, SwayfitWarning, stacklevel=3)


class _Result:
    """A result: its fields as attributes where named, ``to_dict()`` the
    command line's JSON, ``result["key"]`` for the rest."""

    def __init__(self, data: Dict[str, Any]):
        self._data = data

    def to_dict(self) -> Dict[str, Any]:
        """The result as the command line prints it (a deep copy)."""
        return copy.deepcopy(self._data)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __contains__(self, key: str) -> bool:
        return key in self._data

    def keys(self):
        return self._data.keys()

    @property
    def norms(self) -> Optional[Dict[str, Any]]:
        """Where the subject stands against people like them (with ``age``)."""
        return self._data.get("norms")

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(sorted(self._data))})"


class Recording(_Result):
    """What was read from a file, and its COP along the axis analysed."""

    def __init__(self, data: Dict[str, Any], cop_mm: np.ndarray):
        super().__init__(data)
        self.cop_mm = cop_mm

    @property
    def rate_hz(self) -> float:
        """Analysis rate, Hz (the model's 100 Hz: other rates are resampled)."""
        return self._data["rate_hz"]

    @property
    def axis(self) -> str:
        return self._data["axis"]

    @property
    def planar(self) -> Optional[Dict[str, float]]:
        """The clinical 2-D panel, when the file has both axes."""
        return self._data.get("planar")

    @property
    def warnings(self) -> List[str]:
        return self._data["warnings"]


class Measures(_Result):
    """The 15 sway measures under a protocol (and what was read)."""

    @property
    def protocol(self) -> str:
        return self._data["protocol"]

    @property
    def segments(self) -> int:
        return self._data["segments"]

    @property
    def measures(self) -> Dict[str, float]:
        return self._data["measures"]

    @property
    def recording(self) -> Optional[Dict[str, Any]]:
        return self._data.get("recording")


class Fit(_Result):
    """A fit: the parameters with their intervals, the residuals, the spectra."""

    def __init__(self, data: Dict[str, Any], warnings: List[str]):
        super().__init__(data)
        self.warnings = warnings

    @property
    def params(self) -> Dict[str, float]:
        """All seven parameters (units in ``units``)."""
        return self._data["params"]

    @property
    def kp_over_mgh(self) -> float:
        return self._data["kp_over_mgh"]

    @property
    def kd_over_mgh(self) -> float:
        """K_D per m g h, s."""
        return self._data["kd_over_mgh"]

    @property
    def quality(self) -> str:
        return self._data["quality"]

    @property
    def confidence(self) -> Optional[Dict[str, Any]]:
        """Spectral: the 95 % intervals of the free parameters."""
        return self._data.get("confidence")

    @property
    def residuals(self) -> List[Dict[str, Any]]:
        return self._data["residuals"]

    def spectra(self) -> List[Dict[str, np.ndarray]]:
        """Each trial's periodogram and the model's spectrum, as arrays."""
        return [
            {
                "trial": s["trial"],
                "freqs_hz": np.asarray(s["freqs_hz"]),
                "periodogram_mm2_per_hz": np.asarray(s["periodogram_mm2_per_hz"]),
                "model_mm2_per_hz": np.asarray(s["model_mm2_per_hz"]),
            }
            for s in self._data.get("spectra", [])
        ]


def _loads(text: str) -> Dict[str, Any]:
    return json.loads(text)


def read(source: Source, **options: Any) -> Recording:
    """Reads a recording (CSV/TSV, forces and moments, C3D, gzipped or not)."""
    pairs, _ = _options(options)
    name, data = _upload(source)
    text, cop = _swayfit.read(data, pairs)
    return Recording(_loads(text), cop)


def measures(
    source: Optional[Source] = None,
    *,
    cop_mm: Any = None,
    rate_hz: Optional[float] = None,
    ml_mm: Any = None,
    **options: Any,
) -> Measures:
    """The 15 measures of a recording (a path, bytes, or ``cop_mm`` samples
    at ``rate_hz``), as ``swayfit measures`` prints them; protocol
    ``full-record`` unless ``protocol=`` says."""
    [(_, data)] = _uploads(source, cop_mm, rate_hz, ml_mm)
    pairs, _ = _options(options)
    return Measures(_loads(_swayfit.measures(data, pairs)))


def fit(
    source: Optional[Sources] = None,
    *,
    cop_mm: Any = None,
    rate_hz: Optional[float] = None,
    ml_mm: Any = None,
    target: Optional[Mapping[str, Any]] = None,
    threads: int = 1,
    **options: Any,
) -> Fit:
    """Fits the model to recordings (one or several trials of one
    condition, fitted jointly: paths, bytes, or ``cop_mm`` arrays at
    ``rate_hz``) or to reported measures (``target``: ``{"protocol":
    "full-record", "measures": {"RMS": 2.8, …}}``), as ``swayfit fit`` does.
    The GIL is released while it runs."""
    pairs, objects = _options(options)
    if target is not None:
        if source is not None or cop_mm is not None:
            raise TypeError("give recordings or a target, not both")
        text, warns = _swayfit.fit_measures(json.dumps(target), pairs, objects, threads)
    else:
        text, warns = _swayfit.fit(_uploads(source, cop_mm, rate_hz, ml_mm), pairs, objects, threads)
    _warn(warns)
    return Fit(_loads(text), list(warns))


def expected(
    preset: Optional[str] = None,
    *,
    duration_s: float = 60.0,
    protocol: str = "full-record",
    segment_s: Optional[float] = None,
    lowpass_hz: Optional[float] = None,
    height_m: Optional[float] = None,
    mass_kg: Optional[float] = None,
    **params: float,
) -> Measures:
    """The model's expected measures for a parameter set (a preset and the
    parameters that differ: ``kp=``, ``kd=``, ``delay=``…), without
    simulating, as ``swayfit expected`` prints them."""
    p: Dict[str, Any] = dict(params)
    if preset is not None:
        p["preset"] = preset
    text = _swayfit.expected(
        json.dumps(p), float(duration_s), protocol, segment_s, lowpass_hz, height_m, mass_kg
    )
    return Measures(_loads(text))


def simulate(
    preset: Optional[str] = None, *, duration_s: float = 60.0, seed: int = 1, **params: float
) -> Dict[str, Any]:
    """A simulated trial: ``time_s``, ``cop_ap_mm`` and ``com_ap_mm`` as
    NumPy arrays at 100 Hz, and ``fell_at_s`` (None when the model stood)."""
    p: Dict[str, Any] = dict(params)
    if preset is not None:
        p["preset"] = preset
    time_s, cop, com, fell = _swayfit.simulate_trace(json.dumps(p), float(duration_s), int(seed))
    return {"time_s": time_s, "cop_ap_mm": cop, "com_ap_mm": com, "fell_at_s": fell}


def _columns(text: str) -> Dict[str, list]:
    """The CSV table as a dict of columns: numbers as floats (NaN where
    empty), text as strings."""
    rows = list(csv.reader(io.StringIO(text)))
    header, body = rows[0], rows[1:]
    out: Dict[str, list] = {}
    for i, name in enumerate(header):
        cells = [r[i] for r in body]
        try:
            out[name] = [float(c) if c != "" else float("nan") for c in cells]
        except ValueError:
            out[name] = cells
        if all(c == "" for c in cells):
            out[name] = [float("nan")] * len(cells)
    return out


def batch(
    paths: Union[Source, Sequence[Source]],
    *,
    subjects: Optional[Union[str, "os.PathLike[str]"]] = None,
    label: Optional[str] = None,
    jobs: Optional[int] = None,
    shard: Optional[Union[str, Tuple[int, int]]] = None,
    **options: Any,
):
    """Fits every recording of the folders (and their sub-folders) and the
    files given, each on its own, in parallel on ``jobs`` threads (default:
    the cores): the table ``swayfit batch`` writes, as a pandas DataFrame
    when pandas is installed, else a dict of columns. ``subjects`` is the
    subjects table (``file,subject,age,sex,height_m,mass_kg,vision,surface,trial``
    or the BDS info table). ``shard`` (``"2/4"`` or ``(2, 4)``) fits only
    that share of the files, as ``swayfit batch --shard``."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    pairs, objects = _options(options)
    jobs = jobs or os.cpu_count() or 1
    if isinstance(shard, tuple):
        shard = "%d/%d" % shard
    text, warns = _swayfit.batch(
        [os.fspath(p) for p in paths],
        pairs,
        objects,
        None if subjects is None else os.fspath(subjects),
        label,
        int(jobs),
        shard,
    )
    _warn(warns)
    try:
        import pandas as pd
    except ImportError:
        return _columns(text)
    return _typed_frame(pd, text)


Paths = Union[str, "os.PathLike[str]", Sequence[Union[str, "os.PathLike[str]"]]]


def compare(
    first: Paths,
    second: Paths,
    *,
    subjects: Optional[Union[str, "os.PathLike[str]"]] = None,
    first_label: Optional[str] = None,
    second_label: Optional[str] = None,
    jobs: Optional[int] = None,
    page: Optional[Union[str, "os.PathLike[str]"]] = None,
    table: Optional[Union[str, "os.PathLike[str]"]] = None,
    **options: Any,
) -> Dict[str, Any]:
    """Two visits of one person, as ``swayfit compare``: each visit's
    folders or files fitted alike, then per condition (from ``subjects``)
    and quantity the change (second / first) with its 95 % interval and
    whether it exceeds the minimal detectable change. Returns the JSON the
    command line writes (``changes``, ``notes``, ``first``, ``second``);
    ``page`` writes the HTML page and ``table`` the CSV (one row per change)
    to those paths. ``pandas.DataFrame(result["changes"])`` is the table."""
    def paths(p):
        return [os.fspath(x) for x in ([p] if isinstance(p, (str, os.PathLike)) else p)]

    pairs, objects = _options(options)
    text, csv_text, html, warns = _swayfit.compare(
        paths(first),
        paths(second),
        pairs,
        objects,
        None if subjects is None else os.fspath(subjects),
        first_label,
        second_label,
        int(jobs or os.cpu_count() or 1),
    )
    _warn(warns)
    for path, content in ((page, html), (table, csv_text)):
        if path is not None:
            with open(path, "w", encoding="utf-8", newline="") as f:
                f.write(content)
    return _loads(text)


def group(
    paths: Paths,
    *,
    subjects: Union[str, "os.PathLike[str]"],
    effect: Union[str, Sequence[str]] = (),
    covariate: Union[str, Sequence[str]] = (),
    jobs: Optional[int] = None,
    table: Optional[Union[str, "os.PathLike[str]"]] = None,
    **options: Any,
) -> Dict[str, Any]:
    """Group effects, as ``swayfit group``: the study's folders or files
    fitted with its subjects table, and per quantity (K_P/mgh, K_D/mgh, τ_d,
    K_N and the 2-D measures) a mixed model with subject as a random effect
    — ``effect`` among ``vision``, ``surface``, ``sex``; ``covariate``
    ``age`` — its effects as ratios with 95 % intervals, the between-subject,
    condition and repeat SDs, and the counts used. Returns the JSON the
    command line writes; ``table`` writes the CSV (one row per quantity and
    effect)."""
    def names(v):
        return [v] if isinstance(v, str) else list(v)

    def paths_of(p):
        return [os.fspath(x) for x in ([p] if isinstance(p, (str, os.PathLike)) else p)]

    pairs, objects = _options(options)
    text, csv_text, warns = _swayfit.group(
        paths_of(paths),
        pairs,
        os.fspath(subjects),
        names(effect),
        names(covariate),
        objects,
        int(jobs or os.cpu_count() or 1),
    )
    _warn(warns)
    if table is not None:
        with open(table, "w", encoding="utf-8", newline="") as f:
            f.write(csv_text)
    return _loads(text)


def table_columns() -> List[Tuple[str, str, Optional[str]]]:
    """The batch table's columns: ``(name, "text" or "number", unit)``."""
    return _swayfit.table_columns()


def _typed_frame(pd, text: str):
    """The table as a DataFrame typed as ``swayfit batch --out x.parquet``
    writes it (text as strings, numbers as float64, empty cells missing),
    each column's unit in ``frame.attrs["units"]``: ``to_parquet`` then
    writes the command line's columns and types."""
    columns = _swayfit.table_columns()
    dtypes = {name: (str if kind == "text" else "float64") for name, kind, _ in columns}
    frame = pd.read_csv(
        io.StringIO(text), keep_default_na=False, na_values=[""], dtype=dtypes
    )
    frame.attrs["units"] = {name: unit for name, _, unit in columns if unit}
    return frame
