"""The settings, declared once: every key with its type, default, documentation and checks,
the frozen :class:`Settings`, and the rules between keys (:meth:`Settings.from_layers`).

A :class:`Settings` is frozen and complete: every result carries the one it was made with, so a
benchmark or an outside check can recompute the true error in exactly the unit of the stop.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import textwrap
from dataclasses import dataclass

from metric_core import MODELS, closest_name

from ..denoise import DENOISERS, STOP_MIN_SPP
from ..live import parse_address
from ..units import get_unit, unit_names
from ..units.visibility import visibility_kwargs as _visibility_kwargs

SCHEDULES = ("doubling", "fixed", "predictive")
VIEWINGS = ("life-size", "display")
#: The stop's units, from the registry (:mod:`progressive.units`): ``visibility`` (Daly's CSF on
#: contrast at the adaptation luminance, 1 = at the threshold of visibility), ``relative`` (the
#: relative perceptual RMS error of Models 1/3), and any unit registered there (as at import;
#: :func:`choices` reads the registry at the call).
UNITS = unit_names()
#: The quality the built-in defaults stop at (the ``preview`` preset's), JOD.
DEFAULT_QUALITY_JOD = 9.0
ESTIMATORS = ("complex", "magnitude")
#: ``denoise`` values: no denoising, or a registered denoiser.
DENOISE_CHOICES = ("none", *DENOISERS)
#: Models that can drive the stop: those with a linear CSF-filtered spectrum (the registry's
#: ``spectral`` flag), so a frame difference is an error estimate.
CONTROLLER_MODELS = tuple(name for name, m in MODELS.items() if m.spectral)


def setting(
    default,
    doc: str,
    *,
    details: str = "",
    choices=None,
    sampling: bool = True,
    output: bool = True,
    hash_default: bool = True,
):
    """One field of :class:`Settings`: its default and everything the entry points derive.

    ``doc`` is one line (the CLI's help, the plugin's table, ``docs/settings.md``), ``details``
    more for ``help(Settings)``; ``choices`` a callable giving the valid values where they are a
    fixed set (read when needed: a registry may grow). ``sampling``: part of
    :meth:`Settings.sampling_hash` (a checkpoint resumes only under the same); ``output``: part of
    :meth:`Settings.output_items` (a batch skips a finished job only under the same);
    ``hash_default=False``: a setting added later, left out of both while at its default so that
    earlier checkpoints and outputs stay valid.
    """
    return dataclasses.field(
        default=default,
        metadata={
            "doc": doc,
            "details": details,
            "choices": choices,
            "sampling": sampling,
            "output": output,
            "hash_default": hash_default,
        },
    )


@dataclass(frozen=True)
class Settings:
    """Everything that decides how a render proceeds and when it stops.

    Each field is declared once, below, with its one-line documentation: the type table, the
    plugin's parameters, the CLI's help and choices, the job-file keys and ``docs/settings.md``
    come from these declarations (``tests/test_settings_declared.py`` checks those that cannot
    import them). Construction fills in what follows from the values given (the registered
    spelling of a name; the threshold of a ``quality``) and checks the rest (:func:`validate`).
    The rules *between* settings given by a caller (a ``ppd`` means display viewing; a
    ``threshold`` without ``unit`` is in the relative unit; a ``quality`` is in the calibrated
    unit) are :meth:`from_layers`'s, which every entry point uses through :func:`resolve`.
    """

    unit: str = setting(
        "jod",
        "the stop's unit, one of the registry's (progressive.units)",
        choices=unit_names,
        details="``jod``: the JOD a person would give the frame against the converged image, "
        "estimated without a reference (:mod:`progressive.units.jod`); its target is the "
        "quality itself. ``visibility``: RMS visible difference in multiples of the detection "
        "threshold (:mod:`metric_core.visibility`, with the quality calibration's options); "
        "``relative``: Models 1/3's relative perceptual RMS error (0.05 = 5%).",
    )
    quality: float = setting(
        0.0,
        "target in JOD (ColorVideoVDP; 10 = no visible difference; draft 8, preview 9, "
        "final 9.5), the stop's threshold in its unit; 0 = none",
        sampling=False,
        details="In the ``jod`` unit the threshold is the quality itself; the error units map it "
        "through their tables in :mod:`progressive.quality` (the visibility unit's crossings "
        "spread about 2x, the relative unit's 5-6x). It wins over a ``threshold`` given beside "
        "it. The built-in default target is 9.0 JOD.",
    )
    model: str = setting(
        "model3",
        "metric of the relative unit: model3 (Daly, absolute luminance), model1 "
        "(Mannos-Sakrison) or fft",
        choices=lambda: CONTROLLER_MODELS,
        details="See ``progressive compare --list-models``.",
    )
    threshold: float = setting(
        DEFAULT_QUALITY_JOD,
        "the stop's target in unit: an error unit stops at or below it, the jod unit at or "
        "above (a threshold given without unit or quality: the relative unit, e.g. 0.05)",
        sampling=False,
        details="Set from ``quality`` when that is given.",
    )
    min_spp: int = setting(4, "samples per pixel before the stop may trigger", sampling=False)
    max_spp: int = setting(4096, "the hard cap, samples per pixel", sampling=False)
    initial_spp: int = setting(2, "samples per pixel of the first pass")
    schedule: str = setting(
        "predictive",
        "pass sizes: predictive (doubling until there is an estimate, then top-ups "
        "to the estimated need), doubling, or fixed (passes of increment_spp)",
        choices=lambda: SCHEDULES,
        details="``doubling``: each pass as large as all before it, so the frame-to-frame change "
        "is the remaining error; ``fixed``: the change is corrected by ``sqrt(N / k)``; "
        "``predictive``: each top-up between a quarter of and all of what the image has.",
    )
    increment_spp: int = setting(4, "pass size of the fixed schedule, samples per pixel")
    time_limit_s: float = setting(
        0.0,
        "wall-clock cap in seconds, 0 = none",
        sampling=False,
        details="A pass that would overshoot it is shrunk. ``progressive.render``'s and the "
        "plugin's spelling is ``time_limit``.",
    )
    luminance_scale: float = setting(
        100.0, "cd/m^2 per render unit (1.0 white = 100 cd/m^2 on the display by default)"
    )
    viewing: str = setting(
        "display",
        "display (ppd pixels per degree) or life-size (the image subtends the "
        "sensor's own horizontal field of view, the paper's convention)",
        choices=lambda: VIEWINGS,
    )
    ppd: float = setting(
        60.0,
        "pixels per degree of the display (60: a desktop monitor at arm's length); giving "
        "it means viewing = display",
        details="60 is a 24-inch 1440p monitor at 0.7 m, or a 27-inch 1440p one at 0.75 m.",
    )
    fov_deg: float = setting(
        0.0,
        "life-size field of view, degrees; 0 = the sensor's",
        details="A result's settings always hold the value used.",
    )
    estimator: str = setting(
        "complex",
        "relative unit: complex (energy of the CSF-filtered frame difference) or "
        "magnitude (the paper's FFT-magnitude distance, which under-reads at low spp)",
        choices=lambda: ESTIMATORS,
    )
    calibration: float = setting(
        1.0, "factor on the raw estimate (measured in the benchmarks; 1 = uncalibrated)"
    )
    csf: str = setting("", 'relative unit: CSF override by name; "" = the model\'s own')
    decay_guard: bool = setting(
        True,
        "floor each estimate at 0.7 x the last one x sqrt(N_before / N_after)",
        details="Error cannot fall much faster than 1/sqrt(N), so a faster fall means both "
        "frames missed a rare path.",
    )
    adaptive: bool = setting(
        False,
        "region-adaptive: after a whole-frame start, sample only the regions whose own "
        "estimate is above the threshold (needs a box filter)",
        details=":mod:`progressive.loop.adaptive`.",
    )
    tile_px: int = setting(16, "side of an adaptive region, pixels")
    region_min_spp: int = setting(
        16, "samples per pixel of the whole-frame start (every region gets at least this many)"
    )
    denoise: str = setting(
        "none",
        "none, or oidn: stop when the denoised frame (Intel Open Image Denoise, with "
        "albedo and normal) looks converged, and return it",
        choices=lambda: DENOISE_CHOICES,
        details="The stop then judges the *denoised* frame in its own ``unit`` "
        "(:mod:`progressive.loop.denoised`). Whole-frame loop only (not with ``adaptive``).",
    )
    denoise_min_spp: int = setting(
        STOP_MIN_SPP,
        "with denoise: the samples per pixel from which the denoised estimate may stop a render",
        hash_default=False,
        details="Below 32 SURE scatters too much to stop on (``benchmarks/RESULTS.md``); earlier "
        "stops are the raw estimate's.",
    )
    tev: str = setting(
        "",
        "HOST:PORT of a running tev viewer that is sent every pass's frame and its "
        'estimated error per region; "" = none',
        sampling=False,
        output=False,
        details="(:mod:`progressive.live`). It never changes the image: checkpoints and batch "
        "results made without it stay valid.",
    )
    preset: str = setting(
        "", 'the preset (or config file) these settings started from; "" = none', sampling=False
    )

    def __post_init__(self):
        validate(self)
        # Frozen dataclasses set what follows from the values given during construction.
        for key, value in _derived(self).items():
            object.__setattr__(self, key, value)

    def replace(self, **changes) -> Settings:
        """A copy with ``changes`` applied (``None`` values are ignored), validated.

        A new ``threshold`` (in the current unit) without a ``quality`` drops the quality target.
        """
        changes = {k: v for k, v in changes.items() if v is not None}
        _check_keys(changes, source="settings")
        if "threshold" in changes and "quality" not in changes:
            changes["quality"] = 0.0
        return dataclasses.replace(
            self, **{k: _coerce(k, v, "settings") for k, v in changes.items()}
        )

    @classmethod
    def from_layers(cls, base: dict, user: dict, given: dict) -> Settings:
        """Settings from ``base`` (a preset's values, or none), then ``given`` over them, under
        the rules between settings. ``user`` is what the caller stated (its config file and
        ``given``), which the rules read:

        - a ``threshold`` without ``quality`` drops the base's quality target, and without
          ``unit`` it is in the relative unit (a bare threshold's meaning since before the JOD
          targets);
        - a ``quality`` without ``unit`` is in the ``jod`` unit (:data:`QUALITY_UNIT`: the unit
          whose target is the quality itself);
        - a ``ppd`` without ``viewing`` means ``viewing = "display"`` (a display is what has
          pixels per degree);
        - a ``max_spp`` below the base's ``min_spp``, without ``min_spp``, lowers ``min_spp``
          to it (the caller's cap wins over a preset's floor: ``--preset final --max-spp 8``);
        - ``threshold`` and ``quality`` together are an error.
        """
        if "threshold" in user and "quality" in user and user["quality"] > 0:
            raise ValueError("give quality (a JOD) or threshold, not both")
        values = {**base, **given}
        if "threshold" in user and "quality" not in user:
            values["quality"] = 0.0
            if "unit" not in user:
                values["unit"] = BARE_THRESHOLD_UNIT
        elif user.get("quality", 0) > 0 and "unit" not in user:
            values["unit"] = QUALITY_UNIT
        if "ppd" in user and "viewing" not in user:
            values["viewing"] = "display"
        cap = values.get("max_spp")
        if "max_spp" in user and "min_spp" not in user and type(cap) is int and cap >= 1:
            values["min_spp"] = min(values.get("min_spp", cls.min_spp), cap)
        return cls(**values)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def view_kwargs(self) -> dict:
        """``{"ppd": ...}`` or ``{"fov_deg": ...}``: the viewing geometry for metric_core."""
        if self.viewing == "display":
            return {"ppd": self.ppd}
        if not self.fov_deg > 0:
            raise ValueError(
                "life-size viewing needs a field of view: the sensor has none, "
                'so set fov_deg, or use viewing = "display" with ppd'
            )
        return {"fov_deg": self.fov_deg}

    def metric_kwargs(self) -> dict:
        """Keyword arguments for :func:`metric_core.prepare` under these settings (relative)."""
        return dict(
            model=self.model,
            luminance_scale=self.luminance_scale,
            csf=self.csf or None,
            **self.view_kwargs(),
        )

    def visibility_kwargs(self) -> dict:
        """Keyword arguments for :func:`metric_core.prepare_visibility` (the visibility unit):
        the viewing, the luminance scale and the calibrated unit's options (not its pooling)."""
        return _visibility_kwargs(self)

    def target(self) -> dict:
        """The stop's target in both units: JOD (given, or read back from the calibration) and
        the threshold in the stop's unit."""
        jod = self.quality if self.quality > 0 else get_unit(self.unit).quality_for(self.threshold)
        return {
            "quality_jod": jod,
            "threshold": self.threshold,
            "unit": self.unit,
            "quality_given": self.quality > 0,
        }

    def denoised_margin(self) -> float:
        """How much lower than :attr:`threshold` the *denoised* estimate must be for the stop to
        take the denoised frame (>= 1): the calibration's denoised table at this target's JOD
        (:meth:`progressive.quality.QualityCalibration.denoised_margin`); 1 where the target has
        no JOD (a threshold outside the table) or the unit no denoised table."""
        return get_unit(self.unit).denoised_margin(self.target()["quality_jod"])

    def display(self) -> dict:
        """The viewing the stop assumed, for the sidecar."""
        return {
            "viewing": self.viewing,
            "ppd": self.ppd if self.viewing == "display" else None,
            "fov_deg": self.fov_deg if self.viewing == "life-size" else None,
            "luminance_scale_cd_m2": self.luminance_scale,
        }

    def _hashed(self, kind: str) -> dict:
        return {
            k: v
            for k, v in self.as_dict().items()
            if _FIELDS[k].metadata[kind]
            and (_FIELDS[k].metadata["hash_default"] or v != _FIELDS[k].default)
        }

    def output_items(self) -> dict:
        """The values that may change a finished render or its record (a batch's skip test)."""
        return self._hashed("output")

    def sampling_hash(self) -> str:
        """Hash of what decides which samples are drawn and how they are judged.

        A checkpoint is only resumed under the same hash. The threshold, the spp caps and the
        time limit are left out: resuming with a stricter threshold or more time is allowed.
        """
        keep = self._hashed("sampling")
        return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


#: The unit of a ``threshold`` given without ``unit`` (and without ``quality``).
BARE_THRESHOLD_UNIT = "relative"
#: The unit of a ``quality`` given without ``unit``: the one that stops at the JOD itself.
QUALITY_UNIT = "jod"

_FIELDS = {f.name: f for f in dataclasses.fields(Settings)}
#: Each field's Python type, from its annotation.
_TYPES = {
    name: {"str": str, "float": float, "int": int, "bool": bool}[str(f.type)]
    for name, f in _FIELDS.items()
}
#: Fields that change only what is shown while a render runs, never its image (declared with
#: ``sampling=False, output=False``): left out of every hash that decides whether a checkpoint or
#: a finished batch job is still valid.
VIEW_ONLY = tuple(
    name for name, f in _FIELDS.items() if not f.metadata["sampling"] and not f.metadata["output"]
)


def _docstring() -> str:
    lines = [Settings.__doc__.rstrip(), "", "    Attributes", "    ----------"]
    for name, f in _FIELDS.items():
        lines.append(f"    {name} : {_TYPES[name].__name__}")
        text = f.metadata["doc"][0].upper() + f.metadata["doc"][1:] + "."
        if f.metadata["details"]:
            text += " " + f.metadata["details"]
        lines += ["        " + line for line in textwrap.wrap(text, 88)]
    return "\n".join(lines) + "\n"


Settings.__doc__ = _docstring()


def field_names() -> tuple[str, ...]:
    """The settings' names, in declaration order (the job-file keys, the plugin's parameters)."""
    return tuple(_FIELDS)


def field_type(name: str) -> type:
    """Setting ``name``'s Python type (``str``, ``float``, ``int`` or ``bool``)."""
    return _TYPES[name]


def field_doc(name: str) -> str:
    """The one-line documentation of setting ``name`` (the CLI's help, the plugin's table)."""
    return _FIELDS[name].metadata["doc"]


def choices(name: str) -> tuple[str, ...]:
    """The valid values of the setting ``name`` where they are a fixed set (the CLI's choices,
    the plugin's and the docs' tables); KeyError for a setting without one."""
    make = _FIELDS[name].metadata["choices"]
    if make is None:
        raise KeyError(name)
    return tuple(make())


def settings_table() -> str:
    """The settings as a Markdown table: key, type, default, meaning (``docs/settings.md``)."""
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for name, f in _FIELDS.items():
        default = f.default
        if name == "threshold":
            shown = f"`{DEFAULT_QUALITY_JOD:g}` (JOD, the jod unit)"
        elif isinstance(default, str):
            shown = f'`"{default}"`'
        elif isinstance(default, bool):
            shown = f"`{str(default).lower()}`"
        else:
            shown = f"`{default:g}`"
        doc = f.metadata["doc"]
        if f.metadata["choices"] is not None:
            doc += " (" + " \\| ".join(f"`{c}`" for c in choices(name)) + ")"
        rows.append(f"| `{name}` | {_TYPES[name].__name__} | {shown} | {doc} |")
    return "\n".join(rows) + "\n"


def _check_keys(values: dict, *, source: str) -> None:
    for key in values:
        if key not in _FIELDS:
            raise ValueError(
                f"{source}: unknown key '{key}'{closest_name(key, _FIELDS)} "
                f"(valid: {', '.join(_FIELDS)})"
            )


def coerce(key: str, value, source: str):
    """``value`` as setting ``key``'s type (an int for a float, a whole float for an int);
    a ValueError naming ``source`` and the key otherwise."""
    kind = _TYPES[key]
    if kind is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{source}: '{key}' must be true or false, got {value!r}")
        return value
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind is int and isinstance(value, float) and value.is_integer():
        return int(value)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise ValueError(f"{source}: '{key}' must be {kind.__name__}, got {value!r}")
    return value


_coerce = coerce


def _choice(name, value, valid):
    if value not in valid:
        raise ValueError(
            f"unknown {name} '{value}'{closest_name(str(value), valid)} (valid: {', '.join(valid)})"
        )


#: Most samples per pixel any spp setting may ask for: Mitsuba counts a pixel's samples (a
#: sampler's ``sample_count``) in 32 bits.
SPP_LIMIT = 2**32 - 1
_SPP_KEYS = (
    "min_spp",
    "max_spp",
    "initial_spp",
    "increment_spp",
    "region_min_spp",
    "denoise_min_spp",
)
_POSITIVE_KEYS = ("luminance_scale", "ppd", "calibration")


def check_value(key: str, value) -> None:
    """The rules of one setting on its own, each message naming the key and its valid range.

    :func:`validate` applies them to every field and then the rules between settings; a config
    file's values are checked with them on their own too, so a bad value there is refused even
    where a flag replaces it.
    """
    if _TYPES[key] is float and not math.isfinite(value):
        # inf and NaN would pass the range checks below (or fail none of them): a NaN time
        # limit would mean no limit, an infinite threshold an instant "converged".
        raise ValueError(f"{key} must be a finite number, got {value}")
    if key in _SPP_KEYS and not 1 <= value <= SPP_LIMIT:
        raise ValueError(
            f"{key} must be a whole number of samples per pixel from 1 to "
            f"{SPP_LIMIT:,} (Mitsuba counts samples in 32 bits), got {value}"
        )
    if key in _POSITIVE_KEYS and not value > 0:
        raise ValueError(f"{key} must be positive, got {value}")
    choices = {"schedule": SCHEDULES, "viewing": VIEWINGS, "estimator": ESTIMATORS}.get(key)
    if choices is not None:
        _choice(key, value, choices)
    if key == "time_limit_s" and value < 0:
        raise ValueError(f"time_limit_s must be 0 (none) or positive seconds, got {value}")
    if key == "fov_deg" and not 0 <= value < 360:
        raise ValueError(f"fov_deg must be 0 (from the sensor) or in (0, 360) degrees, got {value}")
    if key == "tile_px" and value < 4:
        raise ValueError(f"tile_px must be at least 4 pixels, got {value}")
    if key == "tev" and value:
        parse_address(value)  # the syntax only: nothing is looked up


def _threshold(s: Settings, unit) -> float:
    """The stop's threshold: the quality's, when one is given (the unit's table)."""
    return unit.target_for(s.quality) if s.quality > 0 else s.threshold


def _derived(s: Settings) -> dict:
    """The fields that follow from ``s``'s values (after :func:`validate`): each name in its
    registered spelling, the threshold of a quality."""
    unit = get_unit(s.unit)
    derived = {
        "model": s.model.lower(),
        "unit": unit.name,
        "denoise": s.denoise.lower(),
        "threshold": _threshold(s, unit),
    }
    return {k: v for k, v in derived.items() if v != getattr(s, k)}


def validate(s: Settings) -> None:
    """Check ``s`` (it changes nothing): each setting's own rules (:func:`check_value`), then
    the rules between them; each message names the key and the valid range."""
    for key in _TYPES:
        check_value(key, coerce(key, getattr(s, key), "settings"))
    model = s.model.lower()
    if model not in CONTROLLER_MODELS:
        if model in MODELS:
            raise ValueError(
                f"model '{model}' cannot drive the stop: it has no linear "
                f"CSF-filtered spectrum (use one of {', '.join(CONTROLLER_MODELS)})"
            )
        _choice("model", model, list(CONTROLLER_MODELS))
    unit = get_unit(s.unit)
    if not (s.quality >= 0 and s.quality != float("inf")):
        lo, hi = unit.jod_range()
        raise ValueError(
            f"quality must be a JOD between {lo:g} and {hi:g} (e.g. 9.5), or 0 for "
            f"none, got {s.quality}"
        )
    unit.check_target(_threshold(s, unit))
    if s.min_spp > s.max_spp:
        raise ValueError(
            f"min_spp ({s.min_spp}) is larger than max_spp ({s.max_spp}): "
            "lower min_spp or raise max_spp"
        )
    denoise = s.denoise.lower()
    _choice("denoise", denoise, list(DENOISE_CHOICES))
    if s.adaptive and not unit.supports_regions:
        raise ValueError(
            f"adaptive = true needs per-region estimates, which the unit "
            f"'{unit.name}' does not have: turn adaptive off or use another unit"
        )
    if s.adaptive and denoise != "none":
        raise ValueError(
            f'adaptive = true cannot be combined with denoise = "{denoise}": the '
            "denoised stop judges the whole frame; turn one of them off"
        )
    if s.csf:
        from metric_core.csf import get_csf

        get_csf(s.csf)
