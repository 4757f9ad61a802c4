"""Option parsing shared by verbs that run the pipeline (detect, demo, bench)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..engine import RECOGNISERS, EngineSettings
from ..errors import OptionError
from ..motion.settings import FrameSettings
from ..profiles import profile_names

#: The default profile's smallest object, frame px (the help says what the code uses).
DEFAULT_MIN_OBJECT = FrameSettings().min_object


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        size = int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH (e.g. 640x360), got {text!r}") from None
    if size[0] < 16 or size[1] < 16:
        raise argparse.ArgumentTypeError(f"size must be at least 16x16, got {text!r}")
    return size


def output_path(text: str) -> Path:
    """An ``--out`` path; an empty one is refused (``Path("")`` is the current folder, written into
    without a word)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a path, got an empty one")
    return Path(text)


def parse_overrides(pairs: list[str] | None) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in pairs or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise OptionError(f"--set expects key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def add_frame_range_options(p: argparse.ArgumentParser, title: str = "frame range") -> None:
    r = p.add_argument_group(title)
    r.add_argument("--start", type=int, default=0, help="first frame index (default 0)")
    r.add_argument("--end", type=int, help="stop before this frame index")
    r.add_argument("--step", type=int, default=1, help="process every k-th frame (default 1)")


def add_partial_images_option(p) -> None:
    """``--partial-images`` (detect, scene)."""
    p.add_argument(
        "--partial-images",
        action="store_true",
        help="use the part of a cut-short JPEG that still decodes (rest grey) instead of skipping it",
    )


def add_pipeline_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("processing")
    g.add_argument(
        "--profile",
        default="default",
        help=f"detection profile: {', '.join(profile_names())} (default: default)",
    )
    g.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="change one profile setting (repeatable)"
    )
    g.add_argument(
        "--pair-gap",
        type=int,
        default=1,
        metavar="K",
        help="compare each frame with the K-th processed frame before it (default 1; where --step S is given, K*S frames back)",
    )
    size = g.add_mutually_exclusive_group()
    size.add_argument("--resize", type=parse_size, metavar="WxH", help="process frames at this size")
    size.add_argument(
        "--max-side", type=int, metavar="N", help="process frames scaled to at most N px on the longer side"
    )
    g.add_argument(
        "--min-object",
        type=float,
        metavar="PX",
        help=f"default profile: smallest object to find, in frame px (default {DEFAULT_MIN_OBJECT:g}): sets the working "
        "scale (smaller = finds smaller objects, slower; see docs/default_profile.md)",
    )
    g.add_argument(
        "--exposure-floor",
        type=float,
        metavar="LEVEL",
        help="brighten underexposed video until its brightest pixels reach this gray level, by one "
        "slowly varying gain (default 160 for the default profile, 0 = off; off for thesis)",
    )
    g.add_argument(
        "--keep-bars",
        action="store_true",
        help="process black bars (letterbox, pillarbox) as picture; by default they are cut off and the "
        "results mapped back onto the whole frame",
    )
    g.add_argument(
        "--threads",
        type=int,
        metavar="N",
        help="threads of OpenCV and the learned models (1 = single-threaded, at most 4 per core; default: the libraries' own)",
    )
    g.add_argument("--no-recognition", action="store_true", help="skip labelling objects and the scene")
    g.add_argument(
        "--recogniser",
        choices=RECOGNISERS,
        default=None,
        help="learned (the default profile's): colour rules and case base with the packaged FastestDet "
        "detector's evidence; heuristics (the thesis profile's): the thesis's colour rules and case base alone",
    )
    g.add_argument(
        "--models",
        metavar="DIR",
        help="folder of learned models: its FastestDet replaces the packaged one, its ADE20K scene "
        "parser (needs ai-edge-litert) is added (e.g. ../shared/models)",
    )


def given_pipeline_options(args: argparse.Namespace) -> list[str]:
    """The :func:`add_pipeline_options` a user gave (those whose value is not the default), as flags."""
    return given_options(args, add_pipeline_options)


def given_options(args: argparse.Namespace, add_options) -> list[str]:
    """The options ``add_options(parser)`` adds that a user gave (a value other than the parser's
    default), as flags: the defaults are the parser's own, not written out again."""
    parser = argparse.ArgumentParser(add_help=False)
    add_options(parser)
    defaults = vars(parser.parse_args([]))
    return [
        "--" + dest.replace("_", "-")
        for dest, default in defaults.items()
        if getattr(args, dest, default) != default
    ]


def settings_from_args(args: argparse.Namespace) -> EngineSettings:
    overrides = parse_overrides(args.set)
    min_object = getattr(args, "min_object", None)
    if min_object is not None:
        if args.profile != "default":
            raise OptionError(f"--min-object applies to the default profile, not {args.profile!r}")
        if not min_object > 0:
            raise OptionError(f"--min-object must be a positive number of pixels, got {min_object:g}")
        overrides["min_object"] = str(min_object)
    settings = EngineSettings(
        profile=args.profile,
        overrides=overrides,
        pair_gap=args.pair_gap,
        resize=args.resize,
        max_side=args.max_side,
        threads=args.threads,
        recognise=not args.no_recognition,
        recogniser=args.recogniser,
        models_dir=args.models,
        figures=bool(getattr(args, "figures", None)),
        exposure_floor=getattr(args, "exposure_floor", None),
        crop_bars=not getattr(args, "keep_bars", False),
    )
    settings.validate()
    return settings
