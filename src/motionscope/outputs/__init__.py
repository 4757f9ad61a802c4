"""What a run writes: the sinks the engine hands each frame's result to (``detections.jsonl``,
``summary.json``, masks, scene maps, figures, ``annotated.mp4``), the writers under them, the
exports for other tools (MOT, COCO, CSV), the HTML report and the progress display."""
