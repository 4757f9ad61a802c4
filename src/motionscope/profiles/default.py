"""The ``default`` profile: the best online moving-camera detector we have on a CPU.

Dense DIS optical flow at a reduced working size, a robust homography camera model (pan, tilt,
rotation, zoom, shake), residual motion normalised by the background's own flow noise, temporal
evidence accumulated in camera-compensated coordinates over a short and a long baseline, a mask filled
out from that evidence, and a short-term tracker giving ``track_id``s. See ``docs/default_profile.md``.
"""

from __future__ import annotations

from ..errors import OptionError
from ..motion.detector import DefaultDetector, DefaultSettings
from ._overrides import apply_overrides

DESCRIPTION = (
    "dense flow + robust homography ego-motion, residual-motion evidence accumulated over frames, "
    "mask and tracked boxes (online, CPU, real-time)"
)

#: The settings of this profile: one group per step; every setting of every group can be given by its
#: flat name with ``--set key=value`` (as in 0.1; see :mod:`motionscope.motion.settings`).
Settings = DefaultSettings


#: Largest radius (working px) of the mask filters that ``--set`` accepts.
MAX_RADIUS = 64


def _validate(settings: Settings) -> None:
    """Reject settings the detector cannot run with, as one-line :class:`OptionError`s."""
    from ..motion.camera import HOMOGRAPHY_METHODS
    from ..motion.flow import DIS_PRESETS

    if settings.work_width < 32:
        raise OptionError(f"--set work_width: must be at least 32, got {settings.work_width}")
    for key in ("flow_preset", "aux_flow_preset", "back_flow_preset"):
        if getattr(settings, key) not in DIS_PRESETS:
            raise OptionError(f"--set {key}: choose one of {', '.join(sorted(DIS_PRESETS))}")
    if settings.camera_method not in HOMOGRAPHY_METHODS:
        raise OptionError(f"--set camera_method: choose one of {', '.join(sorted(HOMOGRAPHY_METHODS))}")
    if not 0.0 <= settings.evidence_keep < 1.0:
        raise OptionError(f"--set evidence_keep: must be in [0, 1), got {settings.evidence_keep}")
    if settings.z_high <= settings.z_low or settings.long_gate_high <= settings.long_gate_low:
        raise OptionError("--set z_high/long_gate_high must be greater than z_low/long_gate_low")
    if settings.sample_step < 1 or settings.camera_threshold <= 0:
        raise OptionError("--set sample_step must be >= 1 and camera_threshold > 0")
    if settings.long_gap < 0 or settings.min_hits < 1 or settings.max_misses < 0:
        raise OptionError("--set long_gap and max_misses must be >= 0, min_hits >= 1")
    if settings.min_object < 0 or settings.object_work_px <= 0 or settings.max_work_width < 32:
        raise OptionError("--set min_object must be >= 0, object_work_px > 0 and max_work_width >= 32")
    if not 0 <= settings.flow_finest_scale <= 4 or settings.duplicate_level < 0:
        raise OptionError("--set flow_finest_scale must be in 0..4 and duplicate_level >= 0")
    if not 0.0 < settings.shadow_low < settings.shadow_high <= 1.0 or settings.shadow_chroma < 0:
        raise OptionError("--set shadow_low/shadow_high must satisfy 0 < low < high <= 1, shadow_chroma >= 0")
    if settings.snap_radius < 0 or not 0.0 < settings.snap_level < 1.0:
        raise OptionError("--set snap_radius must be >= 0 and snap_level in (0, 1)")
    for key in ("colour_bins", "hug_bins"):  # bins per channel: bins**3 colour codes
        if not 2 <= getattr(settings, key) <= 32:
            raise OptionError(f"--set {key}: must be in 2..32, got {getattr(settings, key)}")
    if not 0.0 < settings.hug_level_low <= settings.hug_level_high <= 1.0:
        raise OptionError("--set hug_level_low/hug_level_high must satisfy 0 < low <= high <= 1")
    for key in (
        "core_rim_weight",  # of the way back to the region's box: more would turn the box inside out
        "min_area_frac",
        "merge_frac",
        "split_min_fraction",
        "split_motion_fraction",
        "hole_fraction",
    ):
        if getattr(settings, key) > 1.0:
            raise OptionError(f"--set {key}: a fraction, must be in 0..1, got {getattr(settings, key)}")
    for key in ("mask_threshold", "colour_threshold", "hug_threshold"):  # on evidence in [0, 1]
        if not 0.0 < getattr(settings, key) < 1.0:
            raise OptionError(
                f"--set {key}: a level of evidence, must be in (0, 1), got {getattr(settings, key)}"
            )
    for key in ("core_level", "mask_core_level", "component_level"):  # 0 = off
        if not 0.0 <= getattr(settings, key) <= 1.0:
            raise OptionError(
                f"--set {key}: a level of evidence, must be in 0..1, got {getattr(settings, key)}"
            )
    for key in ("guided_radius", "hug_radius", "snap_radius"):  # working px: a few, at most a frame's part
        if getattr(settings, key) > MAX_RADIUS:
            raise OptionError(f"--set {key}: must be in 0..{MAX_RADIUS}, got {getattr(settings, key)}")


def build(overrides: dict[str, str]) -> DefaultDetector:
    """Return a fresh default detector with ``overrides`` (``--set key=value``) applied.

    Parameters
    ----------
    overrides : dict
        Setting name -> value string; unknown names and bad values raise :class:`OptionError`.

    Returns
    -------
    DefaultDetector
    """
    settings = apply_overrides(Settings(), overrides)
    _validate(settings)
    return DefaultDetector(settings)
