"""``motionscope scene INPUT --out DIR [--legend] [--models DIR]``: scene recognition on still images.

Runs scene recognition alone (thesis 3.8-3.9.1) on every image of INPUT (a folder, sorted by name, or
one image file) and writes ``DIR/scene/<name>.png`` (uint8 class ids, image size), ``DIR/scene.jsonl``
(one record per image: name, setting, setting_confidence, parts) and, with ``--legend``, colour
previews in ``DIR/legend/<name>.png``. An earlier run's files of these kinds in DIR are removed first.
With ``--models`` the ADE20K scene model is used (it needs the optional ``ai-edge-litert`` package).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from ..engine import Engine
from ..errors import InputError, OptionError
from ..outputs.sinks import RunInfo, SceneLegendSink, SceneMapSink, SceneRecordSink
from ..outputs.writers import ensure_dir
from ..pipeline import clear_scene_results, refuse_files_in_the_way, run_lock
from ..sources import IMAGE_SUFFIXES, ImageFilesSource, open_source
from .common import add_partial_images_option, output_path


def register(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="label scene parts (sky, road, wall, ...) and indoor/outdoor on images",
        description="Scene parts and setting for every image of a folder (or one image).",
    )
    p.add_argument("input", metavar="INPUT", help="folder of images (sorted by name) or one image file")
    p.add_argument("--out", required=True, type=output_path, metavar="DIR", help="output folder")
    p.add_argument("--legend", action="store_true", help="also write colour previews to DIR/legend/")
    p.add_argument(
        "--models", metavar="DIR", help="models folder: use the ADE20K scene model (needs ai-edge-litert)"
    )
    p.add_argument(
        "--model-alone",
        action="store_true",
        help="with --models: the model's map without the colour rules' texture check (for comparison)",
    )
    p.add_argument("--width", type=int, default=160, help="working width of the colour rules (default 160)")
    add_partial_images_option(p)
    p.set_defaults(func=run)


def image_source(path: Path, partial_images: bool = False) -> ImageFilesSource:
    """The images of a folder (natural name order) or one image; InputError for anything else."""
    if path.is_file() and path.suffix.lower() not in IMAGE_SUFFIXES:  # (not "cannot open video")
        raise InputError(f"{path}: not an image or a folder of images")
    source = open_source(path, partial_images=partial_images)
    if not isinstance(source, ImageFilesSource):
        source.close()
        raise InputError(f"{path}: not an image or a folder of images")
    return source


def run(args) -> int:
    from ..recognition.learned import load_scene_parser
    from ..recognition.recogniser import StillSceneRecogniser
    from ..recognition.scene import SceneRules

    if args.width < 16:
        raise OptionError("--width must be at least 16")
    if args.model_alone and not args.models:
        raise OptionError("--model-alone measures the scene model alone: it needs --models DIR")
    parser = load_scene_parser(args.models, args.model_alone) if args.models else None
    out = Path(args.out)
    # Scene recognition alone: the engine in scene-only mode, with the scene sinks attached.
    engine = Engine(scene_analyser=StillSceneRecogniser(SceneRules(work_width=args.width), parser))
    images = image_source(Path(args.input), args.partial_images)  # opened last: nothing to close before
    sinks = [SceneMapSink(out / "scene")]
    if args.legend:
        sinks.append(SceneLegendSink(out / "legend"))
    sinks.append(SceneRecordSink(out / "scene.jsonl"))  # a record after its image's files
    with contextlib.ExitStack() as held:
        try:
            images.prefetch(1)  # before the last run's files go (a corrupt image alone cleared them)
            ensure_dir(out)
            held.enter_context(run_lock(out))  # (two scene runs cleared each other's maps)
            refuse_files_in_the_way(out, ("scene", "legend") if args.legend else ("scene",))
            clear_scene_results(out, images.files, legend=args.legend)  # one run's files only
        except BaseException:
            images.close()
            raise
        end = engine.run_into(images, sinks, RunInfo(input=str(args.input), source=images))
    skipped = len(images.skipped_frames)
    print(f"scene: {end.frames} image(s) -> {out}" + (f" ({skipped} unreadable, skipped)" if skipped else ""))
    return 0
