"""``motionscope scene INPUT --out DIR [--legend] [--models DIR]``: scene recognition on still images.

Runs scene recognition alone (thesis 3.8-3.9.1) on every image of INPUT (a folder, sorted by name, or
one image file) and writes ``DIR/scene/<name>.png`` (uint8 class ids, image size), ``DIR/scene.jsonl``
(one record per image: name, setting, setting_confidence, parts) and, with ``--legend``, colour
previews in ``DIR/legend/<name>.png``. With ``--models`` the ADE20K scene model is used (it needs the
optional ``ai-edge-litert`` package).
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError, OptionError, OutputError
from ..outputs.writers import ensure_dir, write_png_atomic
from ..sources import ImageFilesSource, open_source


def register(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="label scene parts (sky, road, wall, ...) and indoor/outdoor on images",
        description="Scene parts and setting for every image of a folder (or one image).",
    )
    p.add_argument("input", metavar="INPUT", help="folder of images (sorted by name) or one image file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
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
    p.set_defaults(func=run)


def image_source(path: Path) -> ImageFilesSource:
    """The images of a folder (natural name order) or one image; InputError for anything else."""
    source = open_source(path)
    if not isinstance(source, ImageFilesSource):
        source.close()
        raise InputError(f"{path}: not an image or a folder of images")
    return source


def run(args) -> int:
    from ..recognition.figures import render_scene_legend
    from ..recognition.learned import load_scene_parser
    from ..recognition.scene import SceneRules, part_shares, recognise_scene

    if args.width < 16:
        raise OptionError("--width must be at least 16")
    images = image_source(Path(args.input))
    parser = load_scene_parser(args.models, args.model_alone) if args.models else None
    out = Path(args.out)
    scene_dir = ensure_dir(out / "scene")
    legend_dir = ensure_dir(out / "legend") if args.legend else None
    try:
        jsonl = open(out / "scene.jsonl", "w", encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"cannot write to {out}: {exc.strerror or exc}") from None
    rules = SceneRules(work_width=args.width)
    with jsonl:
        for frame in images:
            bgr = frame.image
            if parser is not None:
                scene_map, setting, confidence = parser.parse(bgr)
                parts = part_shares(scene_map)
            else:
                result = recognise_scene(bgr, rules=rules)
                scene_map, setting, confidence, parts = (
                    result.map,
                    result.setting,
                    result.setting_confidence,
                    result.parts,
                )
            name = frame.name
            write_png_atomic(scene_dir / f"{name}.png", scene_map)
            if legend_dir is not None:
                write_png_atomic(
                    legend_dir / f"{name}.png", render_scene_legend(bgr, scene_map, setting, confidence)
                )
            record = {
                "name": name,
                "setting": setting,
                "setting_confidence": round(float(confidence), 3),
                "parts": {k: round(float(v), 4) for k, v in parts.items()},
            }
            jsonl.write(json.dumps(record) + "\n")
    print(f"scene: {len(images.files)} image(s) -> {out}")
    return 0
