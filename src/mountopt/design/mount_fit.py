"""Mount datasheets: read them, fit a mount model to them (issue 15, item 2).

A datasheet is a CSV table with the columns ``frequency_hz``, ``stiffness_N_per_m``
(magnitude of the dynamic stiffness |K|) and ``loss_angle_deg`` (or ``loss_factor``,
tan of the loss angle), optionally ``amplitude_mm`` (one amplitude: the models are
linear). The fit is a bounded least-squares problem in the logarithms of the
parameters (every one positive) on the residuals

    ln |K_model(f_i)| - ln |K_data(f_i)|       and       delta_model(f_i) - delta_data(f_i) (rad)

(relative stiffness error and loss-angle error weigh alike: 1 % ~ 0.57 deg), solved by
``scipy.optimize.least_squares`` (trust-region reflective) from a few starting points
read off the data, the best kept. What is fitted:

* ``maxwell:N``: ``k`` (the relaxed rate) and N branches ``k_i``, ``tau_i``; ``c = 0``
  (a Prony series; 2N + 1 parameters);
* ``hydraulic``: ``k``, ``c``, ``compliance_upper``, ``track_inertance``,
  ``track_resistance``; the piston area and the lower (bellows) compliance are given
  (defaults 5e-3 m^2 and 1e-8 m^5/N). Without c, K is
  ``(k + a) (s^2 + b s + w_N^2) / (s^2 + b s + w_D^2)`` with ``a = A_p^2 / C_1``,
  ``b = R / I``, ``w_D^2 = (1/C_1 + 1/C_2) / I``: four numbers, which the seven
  physical parameters (k, A_p, C_1, C_2, I, R and the scale) cannot all be read from.
  Scaling A_p by s and C, 1/I, 1/R by s^2 leaves K unchanged, and for every C_2 there
  is one (k, C_1, I, R) with the same K: so A_p and C_2 are fixed and the other five
  are determined (docs/model.md section 14.3).

A fit is an answer only within its error bound: an RMS stiffness error of at most
:data:`MAX_RMS_ERROR_PERCENT` and an RMS loss-angle error of at most
:data:`MAX_LOSS_ANGLE_RMS_ERROR_DEG` (:func:`check_fit`; ``mountopt mount fit`` exits 1
with one line and writes nothing otherwise). Datasheet rates outside the plausible range
of the engine key the fit sets (``mounts.k``, ``mount.<name>.k_<dir>``; the schema's) are
refused before any fit (:func:`check_datasheet_range`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mountopt.errors import MountoptInputError, NotConvergedError, finite_cell
from mountopt.model.mount_models import MountModel, loss_angle_deg, parse_model
from mountopt.model.mount_states import EngineMountDirection

REQUIRED = ("frequency_hz", "stiffness_N_per_m")
LOSS_COLUMNS = ("loss_angle_deg", "loss_factor")
#: Default effective piston area of a hydraulic fit (m^2, a ~80 mm mount).
DEFAULT_PISTON_AREA = 5e-3
#: Default lower (bellows) chamber compliance of a hydraulic fit (m^5/N).
DEFAULT_COMPLIANCE_LOWER = 1e-8
#: The error bound of a fit (RMS over the datasheet points): beyond it the model does
#: not describe the data (a wrong model, or data no mount of the bounds below has) and
#: no parameters are reported. 2 % noise gives 1.5-2 %, maxwell:1 on the example rubber
#: mount 4.7 % and 3.4 deg, maxwell:N on the example hydromount 15.5 % and 9.2 deg; a
#: datasheet of 1e11 N/m (every parameter at its bound) 97 %.
MAX_RMS_ERROR_PERCENT = 25.0
MAX_LOSS_ANGLE_RMS_ERROR_DEG = 15.0
#: Bounds of the fitted parameters (their engine keys' plausible ranges, tightened to
#: what a road-vehicle mount can have so the search stays finite).
BOUNDS = {
    "k": (1.0, 1e9), "c": (1e-3, 1e6), "tau": (1e-7, 100.0),
    "compliance_upper": (1e-16, 1e-3),
    "track_inertance": (1.0, 1e12), "track_resistance": (1.0, 1e14),
}


@dataclass
class Datasheet:
    """Dynamic stiffness magnitude (N/m) and loss angle (deg) against frequency (Hz)."""

    frequency_hz: np.ndarray
    stiffness: np.ndarray
    loss_angle_deg: np.ndarray
    amplitude_mm: float | None = None
    source: str = ""


def read_datasheet(path: str | Path) -> Datasheet:
    """Read and check a datasheet CSV (``#`` comment lines allowed); one-line
    :class:`MountoptInputError` naming the file, row and column otherwise."""
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")  # with or without a BOM
    except (OSError, UnicodeDecodeError) as err:
        raise MountoptInputError(f"datasheet {name}: cannot be read ({err})") from None
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise MountoptInputError(f"datasheet {name}: no table (needs a header line with "
                                 "frequency_hz, stiffness_N_per_m, loss_angle_deg)")
    rows = list(csv.reader(lines))
    header = [h.strip() for h in rows[0]]
    for col in REQUIRED:
        if col not in header:
            raise MountoptInputError(
                f"datasheet {name}: column {col!r} missing; columns: {', '.join(header)} "
                "(needs frequency_hz, stiffness_N_per_m and loss_angle_deg or loss_factor)")
    loss = [c for c in LOSS_COLUMNS if c in header]
    if not loss:
        raise MountoptInputError(f"datasheet {name}: column 'loss_angle_deg' (or "
                                 f"'loss_factor') missing; columns: {', '.join(header)}")
    if len(loss) == 2:
        raise MountoptInputError(f"datasheet {name}: both loss_angle_deg and loss_factor "
                                 "given; give one")
    cols = list(REQUIRED) + loss + (["amplitude_mm"] if "amplitude_mm" in header else [])
    data = {c: [] for c in cols}
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise MountoptInputError(f"datasheet {name}, line {r}: {len(row)} fields, the "
                                     f"header has {len(header)}")
        for c in cols:
            data[c].append(finite_cell(row[header.index(c)].strip(),
                                       f"datasheet {name}, line {r}: {c}"))
    f = np.array(data["frequency_hz"])
    K = np.array(data["stiffness_N_per_m"])
    if loss[0] == "loss_factor":
        eta = np.array(data["loss_factor"])
        bad = np.flatnonzero(eta < 0)
        if bad.size:
            raise MountoptInputError(f"datasheet {name}, line {bad[0] + 2}: loss_factor = "
                                     f"{eta[bad[0]]:g}: must be >= 0 (a passive mount)")
        delta = np.degrees(np.arctan(eta))
    else:
        delta = np.array(data["loss_angle_deg"])
    for values, col, ok, what in (
            (f, "frequency_hz", f > 0, "must be > 0"),
            (K, "stiffness_N_per_m", K > 0, "must be > 0"),
            (delta, "loss_angle_deg", (delta >= 0) & (delta < 90),
             "must lie in 0 .. 90 deg (0 <= delta < 90: a passive mount)")):
        bad = np.flatnonzero(~ok)
        if bad.size:
            raise MountoptInputError(f"datasheet {name}, line {bad[0] + 2}: {col} = "
                                     f"{values[bad[0]]:g}: {what}")
    if f.size < 2:
        raise MountoptInputError(f"datasheet {name}: {f.size} data row(s); a fit needs "
                                 "more points than parameters")
    step = np.flatnonzero(np.diff(f) <= 0)
    if step.size:
        i = step[0] + 1
        raise MountoptInputError(f"datasheet {name}, line {i + 2}: frequency_hz = {f[i]:g} "
                                 f"after {f[i - 1]:g}: frequencies must increase strictly "
                                 "(sort the table; one amplitude per datasheet)")
    amp = None
    if "amplitude_mm" in data:
        a = np.array(data["amplitude_mm"])
        if np.any(a <= 0):
            raise MountoptInputError(f"datasheet {name}: amplitude_mm must be > 0")
        if np.ptp(a) > 1e-12 * np.max(a):
            raise MountoptInputError(f"datasheet {name}: amplitude_mm takes several values "
                                     f"({a.min():g} .. {a.max():g} mm); the mount models are "
                                     "linear: give one amplitude's rows")
        amp = float(a[0])
    return Datasheet(f, K, delta, amp, name)


@dataclass
class MountFit:
    """A fitted mount model: parameters (name -> value, the fixed ones included), the
    fit at the datasheet points and its errors."""

    model: MountModel
    parameters: dict[str, float]
    fixed: tuple[str, ...]
    sheet: Datasheet
    stiffness: np.ndarray
    loss_angle_deg: np.ndarray
    cost: float
    nfev: int
    success: bool
    message: str
    extra: dict = field(default_factory=dict)

    @property
    def stiffness_error_percent(self) -> np.ndarray:
        return 100 * (self.stiffness / self.sheet.stiffness - 1)

    @property
    def loss_angle_error_deg(self) -> np.ndarray:
        return self.loss_angle_deg - self.sheet.loss_angle_deg

    @property
    def rms_error_percent(self) -> float:
        return float(np.sqrt(np.mean(self.stiffness_error_percent**2)))

    @property
    def loss_angle_rms_error_deg(self) -> float:
        return float(np.sqrt(np.mean(self.loss_angle_error_deg**2)))

    def points(self) -> list[dict]:
        """Per datasheet point: data, fit and errors."""
        return [{"frequency_hz": float(f), "stiffness_N_per_m": float(k),
                 "fit_stiffness_N_per_m": float(kf), "stiffness_error_percent": float(e),
                 "loss_angle_deg": float(d), "fit_loss_angle_deg": float(df),
                 "loss_angle_error_deg": float(de)}
                for f, k, kf, e, d, df, de in zip(
                    self.sheet.frequency_hz, self.sheet.stiffness, self.stiffness,
                    self.stiffness_error_percent, self.sheet.loss_angle_deg,
                    self.loss_angle_deg, self.loss_angle_error_deg, strict=True)]

    def to_dict(self) -> dict:
        return {"model": self.model.label, "parameters": dict(self.parameters),
                "fixed": list(self.fixed),
                "rms_error_percent": self.rms_error_percent,
                "loss_angle_rms_error_deg": self.loss_angle_rms_error_deg,
                "points": self.points(), "datasheet": self.sheet.source,
                "evaluations": self.nfev}


def check_fit(fit: MountFit) -> None:
    """:class:`NotConvergedError` (one line: the errors, the bound, the parameters left
    at a bound of the search) unless ``fit`` is within its error bound."""
    rms, loss = fit.rms_error_percent, fit.loss_angle_rms_error_deg
    if rms <= MAX_RMS_ERROR_PERCENT and loss <= MAX_LOSS_ANGLE_RMS_ERROR_DEG:
        return
    free = [n for n in fit.parameters if n not in fit.fixed]
    stuck = [n for n in free if any(math.isclose(fit.parameters[n], b, rel_tol=1e-6)
                                    for b in _bound(n))]
    note = ("; at a bound of the search: " + ", ".join(
        f"{n} = {fit.parameters[n]:.4g}" for n in stuck)) if stuck else ""
    raise NotConvergedError(
        f"datasheet {fit.sheet.source}: no {fit.model.label} fit: rms error "
        f"{rms:.3g} % (stiffness) and {loss:.3g} deg (loss angle), the bound is "
        f"{MAX_RMS_ERROR_PERCENT:g} % and {MAX_LOSS_ANGLE_RMS_ERROR_DEG:g} deg{note}; "
        "try another --model; nothing written")


def rate_key(engine, name: str, direction: str) -> str:
    """The engine key of the rate a fit on mount ``name`` sets (planar ``mounts.k``,
    spatial ``mount.<name>.k_<direction>``): its schema range bounds a datasheet."""
    return engine.parts.body.rate_key(name, direction)


def check_datasheet_range(sheet: Datasheet, key: str) -> None:
    """One-line :class:`MountoptInputError` (file, line, column, value, range) for a
    datasheet stiffness outside the plausible range of engine key ``key``."""
    import operator

    from mountopt.description.engine import field_info
    from mountopt.description.schema import range_of, unit_of

    f = field_info(key)
    tests = [(getattr(m, a), op) for m in f.metadata
             for a, op in (("gt", operator.gt), ("ge", operator.ge), ("lt", operator.lt),
                           ("le", operator.le)) if getattr(m, a, None) is not None]
    bad = [i for i, k in enumerate(sheet.stiffness) if not all(op(k, b) for b, op in tests)]
    if not bad:
        return
    i = bad[0]
    lines = _data_line_numbers(sheet)
    line = lines[i] if lines is not None and len(lines) == sheet.stiffness.size else i + 2
    raise MountoptInputError(
        f"datasheet {sheet.source}, line {line}: stiffness_N_per_m = "
        f"{sheet.stiffness[i]:g}: outside the plausible range of {key} ({range_of(f)} "
        f"{unit_of(f)})")


def _data_line_numbers(sheet: Datasheet) -> list[int] | None:
    """File line numbers (1-based) of the datasheet's data rows (the lines that are not
    blank, not ``#`` comments and not the header), or None if the file cannot be read."""
    try:
        text = Path(sheet.source).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError):
        return None
    rows = [n for n, ln in enumerate(text.splitlines(), start=1)
            if ln.strip() and not ln.lstrip().startswith("#")]
    return rows[1:]


def _free_and_fixed(model: MountModel, piston_area: float, compliance_lower: float
                    ) -> tuple[list[str], dict]:
    if model.kind == "maxwell":
        return [n for n in model.parameter_names() if n != "c"], {"c": 0.0}
    if model.kind == "hydraulic" and not model.decoupler:
        fixed = {"piston_area": float(piston_area),
                 "compliance_lower": float(compliance_lower)}
        return [n for n in model.parameter_names() if n not in fixed], fixed
    raise MountoptInputError(f"--model {model.label}: fits maxwell:N (N = 1..5) or "
                             "hydraulic")


def _bound(name: str) -> tuple[float, float]:
    if name.startswith("tau"):
        return BOUNDS["tau"]
    if name[0] == "k":
        return BOUNDS["k"]
    return BOUNDS[name]


def _guesses(model: MountModel, sheet: Datasheet, fixed: dict) -> list[dict]:
    """Starting points read off the data (several; the best fit is kept)."""
    f, K, d = sheet.frequency_hz, sheet.stiffness, np.radians(sheet.loss_angle_deg)
    w = 2 * np.pi * f
    k_lo = float(K[0] * np.cos(d[0]))
    k_hi = float(K[-1] * np.cos(d[-1]))
    out = []
    if model.kind == "maxwell":
        n = model.n_branches
        for frac in (0.9, 0.6):
            k0 = max(k_lo * frac, 1.0)
            taus = 1 / np.geomspace(w[-1], w[0], n + 2)[1:-1]
            kb = max((k_hi - k0) / n, 1e-3 * k0)
            g = {"k": k0}
            for i in range(n):
                g[f"k{i + 1}"], g[f"tau{i + 1}"] = kb, float(taus[i])
            out.append(g)
        return out
    A = fixed["piston_area"]
    i_peak = int(np.argmax(d))
    w_p = float(w[i_peak])
    c0 = max(float(K[-1] * np.sin(d[-1]) / w[-1]) * 0.5, 1e-2)
    C2 = fixed["compliance_lower"]
    for k_frac in (0.9, 0.6, 0.3):
        for zeta in (0.1, 0.4):
            k0 = max(k_lo * k_frac, 1.0)
            a = max(k_hi - k0, 0.2 * k0)  # A^2 / C1 ~ the rise over the fluid resonance
            C1 = min(A**2 / a, 0.5 * C2)
            I = (1 / C1 + 1 / C2) / w_p**2
            R = 2 * zeta * math.sqrt(I / C1)
            out.append({"k": k0, "c": c0, "compliance_upper": C1, "track_inertance": I,
                        "track_resistance": R})
    return out


def fit_mount(sheet: Datasheet, model: MountModel | str,
              piston_area: float = DEFAULT_PISTON_AREA,
              compliance_lower: float = DEFAULT_COMPLIANCE_LOWER) -> MountFit:
    """Fit ``model`` (a :class:`MountModel` or ``"maxwell:3"``, ``"hydraulic"``) to the
    datasheet; :class:`MountoptInputError` if the data cannot determine it (fewer points
    than parameters)."""
    from scipy.optimize import least_squares

    if isinstance(model, str):
        try:
            model = parse_model(model)
        except ValueError as err:
            raise MountoptInputError(f"--model {model}: {err}") from None
    free, fixed = _free_and_fixed(model, piston_area, compliance_lower)
    n_data = 2 * sheet.frequency_hz.size
    if sheet.frequency_hz.size < len(free):
        raise MountoptInputError(
            f"datasheet {sheet.source}: {sheet.frequency_hz.size} points for the "
            f"{len(free)} parameters of {model.label} ({', '.join(free)}): give at least "
            f"{len(free)} frequencies")
    w = 2 * np.pi * sheet.frequency_hz
    lnK = np.log(sheet.stiffness)
    delta = np.radians(sheet.loss_angle_deg)
    lo = np.log([_bound(n)[0] for n in free])
    hi = np.log([_bound(n)[1] for n in free])

    def params(z):
        return {**fixed, **dict(zip(free, np.exp(z), strict=True))}

    def residual(z):
        K = model.stiffness(w, params(z))
        return np.concatenate([np.log(np.abs(K)) - lnK, np.angle(K) - delta])

    best = None
    for g in _guesses(model, sheet, fixed):
        z0 = np.clip(np.log([g[n] for n in free]), lo + 1e-9, hi - 1e-9)
        with np.errstate(all="ignore"):
            res = least_squares(residual, z0, bounds=(lo, hi), method="trf",
                                x_scale=1.0, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                                max_nfev=400 * len(free))
        if np.all(np.isfinite(res.fun)) and (best is None or res.cost < best.cost):
            best = res
    if best is None:
        raise MountoptInputError(f"datasheet {sheet.source}: the {model.label} model cannot "
                                 "be evaluated at any starting point")
    par = params(best.x)
    if model.kind == "maxwell":  # branches in order of relaxation time
        order = sorted(range(model.n_branches), key=lambda i: par[f"tau{i + 1}"])
        par = {**{k: par[k] for k in ("k", "c")},
               **{f"{s}{j + 1}": par[f"{s}{i + 1}"] for j, i in enumerate(order)
                  for s in ("k", "tau")}}
        par = {n: par[n] for n in model.parameter_names()}
    par = {n: float(par[n]) for n in model.parameter_names()}
    K = model.stiffness(w, par)
    return MountFit(model=model, parameters=par, fixed=tuple(fixed), sheet=sheet,
                    stiffness=np.abs(K), loss_angle_deg=loss_angle_deg(K),
                    cost=float(best.cost), nfev=int(best.nfev), success=bool(best.success),
                    message=str(best.message), extra={"n_residuals": n_data})


def synthetic_datasheet(model: MountModel, par: dict, frequency_hz: np.ndarray,
                        noise: float = 0.0, loss_noise_deg: float = 0.0,
                        seed: int = 0) -> Datasheet:
    """A datasheet generated from ``model`` with ``par``: |K| times (1 + noise N(0,1)),
    the loss angle plus loss_noise_deg N(0,1) (the examples' and the tests' data)."""
    rng = np.random.default_rng(seed)
    K = model.stiffness(2 * np.pi * np.asarray(frequency_hz, float), par)
    mag = np.abs(K) * (1 + noise * rng.standard_normal(K.size))
    delta = loss_angle_deg(K) + loss_noise_deg * rng.standard_normal(K.size)
    return Datasheet(np.asarray(frequency_hz, float), mag, np.clip(delta, 0.0, 89.9),
                     None, "synthetic")


def write_datasheet(sheet: Datasheet, path: str | Path, header: str = "") -> None:
    """Write a datasheet CSV (``#`` comment lines from ``header`` first)."""
    lines = [f"# {ln}" for ln in header.splitlines()]
    lines.append("frequency_hz,stiffness_N_per_m,loss_angle_deg")
    lines += [f"{f:.6g},{k:.8g},{d:.6g}" for f, k, d in
              zip(sheet.frequency_hz, sheet.stiffness, sheet.loss_angle_deg, strict=True)]
    Path(path).write_text("\n".join(lines) + "\n")


# -- an engine's mounts ------------------------------------------------------------
def engine_mount_directions(engine) -> list[EngineMountDirection]:
    """Every mount direction of ``engine`` with its model and values (its body kind's:
    planar A and B vertical, and lateral with ``model.lateral``; spatial every
    ``[[mount]]`` along u, v, w)."""
    return engine.parts.body.mount_directions(engine)


def check_fit_target(engine, name: str, direction: str) -> None:
    """One-line :class:`MountoptInputError` unless ``name``/``direction`` can take a fit
    on ``engine`` (its body kind says: see :func:`fitted_engine_values`): checked
    before any fit."""
    engine.parts.body.check_fit_target(engine, name, direction)


def fitted_engine_values(engine, fit: MountFit, name: str, direction: str) -> dict:
    """``{engine key: value}`` that put ``fit`` on mount ``name`` (planar: the vertical
    model of A and B, which share it; spatial: ``[[mount]]`` ``name`` along
    ``direction``), clearing the keys of any other model."""
    check_fit_target(engine, name, direction)
    return engine.parts.body.fitted_values(engine, fit.model.kind, fit.parameters, name,
                                           direction)
