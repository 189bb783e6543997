"""`mlr learn`, `mlr example`, `mlr index`, `mlr info` and `mlr convert`: models from the
command line."""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path
from typing import List, Optional

import numpy as np

import mlr
from mlr import _core
from mlr._progress import ProgressBar
from mlr.watch import DEFAULT_STEPS as WATCH_STEPS
from mlr.watch import DEFAULT_THRESHOLD as WATCH_THRESHOLD
from mlr.cli.args import CliError, crop, fusion, inputs, size
from mlr.model import Model

# `mlr learn ROOT`'s defaults, chosen by bench/defaults_sweep.py (README: choosing the defaults)

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".pgm", ".ppm", ".tif", ".tiff", ".webp"}


def _natural_key(path: Path):
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


def _image_files(folder: Path) -> List[Path]:
    files = sorted((p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=_natural_key)
    if not files:
        raise CliError(f"{folder}: no image files ({', '.join(sorted(IMAGE_SUFFIXES))})")
    return files


def _load_folder(folder: Path, gray: bool, resize: Optional[tuple], quiet: bool):
    files = _image_files(folder)
    first = mlr.read_image(str(files[0]))
    height, width = first.shape[:2]
    channels = 1 if first.ndim == 2 else first.shape[2]
    out_h, out_w = resize if resize else (0, 0)
    pre = mlr.Preprocess.image(height, width, channels, gray=gray and channels == 3,
                               height=out_h, width=out_w)
    bar = None if quiet else ProgressBar("reading")
    try:
        X = _core.load_images([str(f) for f in files], pre, bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    return X, pre, f"{len(files)} images of {height} x {width} x {channels} from {folder}"


def _is_memory(folder: Path) -> bool:
    """A recording, or a folder holding recordings."""
    if (folder / "recording.json").is_file():
        return True
    return any((p / "recording.json").is_file() for p in folder.iterdir() if p.is_dir())


def _load_npy(path: Path, gray: bool, resize: Optional[tuple]):
    try:
        data = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError) as e:
        raise CliError(f"{path}: not a readable .npy file ({e})") from None
    if data.dtype not in (np.uint8, np.float32):
        raise CliError(f"{path}: expected dtype uint8 or float32, got {data.dtype}")
    if data.ndim == 2:
        if gray or resize:
            raise CliError(f"{path}: --gray and --resize need images (t, h, w[, c]), got (t, d)")
        return data, mlr.Preprocess.vector(data.shape[1]), f"{data.shape[0]} samples of {data.shape[1]} values from {path}"
    if data.ndim not in (3, 4) or (data.ndim == 4 and data.shape[3] not in (1, 3)):
        raise CliError(f"{path}: expected (t, d), (t, h, w) or (t, h, w, 1 or 3), got shape {data.shape}")
    t, h, w = data.shape[:3]
    c = 1 if data.ndim == 3 else data.shape[3]
    what = f"{t} images of {h} x {w} x {c} from {path}"
    if not (gray or resize):
        flat = data.reshape(t, -1)
        return flat, mlr.Preprocess.image(h, w, c, gray=False), what
    if data.dtype != np.uint8:
        raise CliError(f"{path}: --gray and --resize need uint8 images, got {data.dtype}")
    out_h, out_w = resize if resize else (0, 0)
    pre = mlr.Preprocess.image(h, w, c, gray=gray and c == 3, height=out_h, width=out_w)
    X = np.empty((t, pre.n_features), np.uint8)
    for i in range(t):
        X[i] = pre.apply(np.ascontiguousarray(data[i]))
    return X, pre, what


def describe(e: mlr.Eigenspace, limit: int = 8) -> str:
    ratios = e.explained_variance_ratio
    shares = ", ".join(f"{100 * r:.1f}%" for r in ratios[:limit])
    more = f", ... ({e.n_components - limit} more)" if e.n_components > limit else ""
    values = " ".join(f"{v:.4g}" for v in e.singular_values[:limit])
    pre = e.preprocess
    if pre.kind == "image":
        h, w, c = pre.output_shape
        transform = f"image {pre.input_shape[0]} x {pre.input_shape[1]} x {pre.input_shape[2]}"
        transform += f" -> {'gray ' if pre.gray else ''}{h} x {w} x {c}"
    elif pre.kind == "fused":
        transform = "fused: " + " + ".join(f"{p.channel} ({p.kind}, weight {p.weight:g})" for p in pre.parts)
        transform += f" = {pre.n_features} values"
    else:
        transform = f"vector of {pre.n_features}"
    return (
        f"  components        {e.n_components} of {e.n_features} features (learned from {e.n_samples} samples)\n"
        f"  retained variance {100 * ratios.sum():.2f}%  (each: {shares}{more})\n"
        f"  singular values   {values}{' ...' if e.n_components > limit else ''}\n"
        f"  preprocessing     {transform}"
    )


def _learn_memory(args: argparse.Namespace) -> int:
    """`mlr learn ROOT`: a model (eigenspace, memory index, card) in one file."""
    root = Path(args.input)
    if (root / "recording.json").is_file():
        raise CliError(f"{root} is one recording: learn from its memory root, {root.parent}")
    inputs = args.inputs
    if inputs is None and (args.channel or args.fuse):
        # the older options: one image channel, fused with numeric ones
        inputs = [(args.channel or _only_image(root), None)]
        for name, weight in args.fuse or []:
            if name == "image":
                inputs[0] = (inputs[0][0], weight)
            else:
                inputs.append((name, weight))
        if args.fuse and inputs[0][1] is None:
            inputs[0] = (inputs[0][0], 1.0)
    rule = dict(n_components=args.n_components, retained_variance=args.retained_variance,
                max_components=args.max_components)  # none given: Model.learn's defaults
    t0 = time.perf_counter()
    model = Model.learn(root, inputs, args.outputs, resize=args.resize, gray=not args.color, crop=args.crop,
                        normalize=args.normalize, watch=args.watch, watch_threshold=args.watch_threshold,
                        watch_steps=args.watch_steps, watch_clearance=args.watch_clearance,
                        rule=args.rule, novelty_threshold=None if args.novelty_threshold < 0 else args.novelty_threshold,
                        method=args.method, seed=args.seed, progress=not args.quiet,
                        memory_limit=args.memory_limit, **rule)
    card = model.card
    print(f"learned from {card['samples']} samples of {card['recordings']} recording(s) in {root} in "
          f"{time.perf_counter() - t0:.2f} s ({args.method} method, {mlr.cpu_info()['active']} kernels)")
    print(describe(model.eigenspace))
    out = Path(args.out) if args.out else root.parent / "model.mlr"
    model.save(out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB: the eigenspace, the memory index of "
          f"{len(model)} samples -> {', '.join(card['outputs'])}, and the card)")
    return 0


def _only_image(root: Path) -> str:
    memory = mlr.Memory.open(root)
    if not memory.recordings:
        raise CliError(f"{root}: no readable recordings ({'; '.join(memory.skipped)})")
    images = [c.name for c in memory.recordings[0].schema.channels if c.kind == "image"]
    if len(images) != 1:
        raise CliError(f"{root}: expected one image channel, got {len(images)}: name one with --channel")
    return images[0]


def cmd_learn(args: argparse.Namespace) -> int:
    source = Path(args.input)
    if args.threads:
        mlr.set_num_threads(args.threads)
    if source.is_dir() and _is_memory(source):
        return _learn_memory(args)
    if args.inputs or args.fuse or args.channel or args.outputs or args.crop or args.normalize or args.watch:
        raise CliError("--inputs, --fuse, --channel, --outputs, --crop, --normalize and --watch are for memory "
                       "roots (folders of recordings)")
    t0 = time.perf_counter()
    if source.is_dir():
        X, pre, what = _load_folder(source, gray=not args.color, resize=args.resize, quiet=args.quiet)
    elif source.suffix == ".npy" and args.memory_limit:
        X = np.load(source, mmap_mode="r")  # read a chunk at a time by learning, not through the mapping
        if X.dtype != np.uint8 or X.ndim != 2 or args.gray or args.resize:
            raise CliError(f"{source}: --memory-limit learns a .npy of uint8 rows (t, d) as they are, got "
                           f"{X.dtype} {X.shape}{' with --gray/--resize' if args.gray or args.resize else ''}")
        pre, what = None, f"{source} ({X.shape[0]} rows of {X.shape[1]} bytes, out of core)"
    elif source.suffix == ".npy":
        X, pre, what = _load_npy(source, gray=args.gray, resize=args.resize)
    elif source.exists():
        raise CliError(f"{source}: expected a memory root, a folder of images or a .npy file")
    else:
        raise CliError(f"{source}: no such file or folder")
    t_read = time.perf_counter() - t0
    print(f"read {what} in {t_read:.2f} s")
    t1 = time.perf_counter()
    eigenspace = mlr.learn(
        X,
        n_components=args.n_components,
        retained_variance=args.retained_variance,
        max_components=args.max_components,
        method=args.method,
        seed=args.seed,
        preprocess=pre,
        progress=not args.quiet,
        memory_limit=args.memory_limit,
    )
    t_learn = time.perf_counter() - t1
    info = mlr.cpu_info()
    print(f"learned in {t_learn:.3f} s ({args.method} method, {info['active']} kernels, "
          f"{info['threads']} threads)")
    print(describe(eigenspace))
    if args.out:
        out = Path(args.out)
    else:
        out = source.parent / "model.mlr" if source.is_dir() else source.with_suffix(".mlr")
    if out.suffix == ".xml":
        eigenspace.to_opencv(str(out))
    else:
        eigenspace.save(str(out))
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    return 0


def cmd_example(args: argparse.Namespace) -> int:
    from mlr.examples import write_example

    height, width = args.size
    t0 = time.perf_counter()
    images = write_example(args.dir, frames=args.frames, height=height, width=width, seed=args.seed)
    print(f"wrote {args.frames} frames of {height} x {width} to {images} and the commands to "
          f"{Path(args.dir) / 'commands.csv'} in {time.perf_counter() - t0:.2f} s")
    print(f"next: mlr learn {images}")
    return 0


def _read_commands(path: Path, count: int) -> np.ndarray:
    """A CSV of commands, one row per frame: a header, then numbers; a first column
    named 'frame' (or 'index') is the frame number and is dropped."""
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if len(rows) < 2:
        raise CliError(f"{path}: expected a header and one row per frame, got {len(rows)} lines")
    header, body = rows[0], rows[1:]
    drop = 1 if header and header[0].strip().lower() in ("frame", "index") else 0
    try:
        values = np.array([[float(v) for v in row[drop:]] for row in body], dtype=np.float32)
    except ValueError as e:
        raise CliError(f"{path}: expected numbers after the header ({e})") from None
    if values.ndim != 2 or values.shape[0] != count:
        raise CliError(f"{path}: expected {count} rows of commands (one per image), got {len(body)}")
    return values


def cmd_index(args: argparse.Namespace) -> int:
    model_path, images = Path(args.model), Path(args.images)
    e = _load_model(model_path)[0]
    if not images.is_dir():
        raise CliError(f"{images}: expected a folder of images")
    files = _image_files(images)
    pre = e.preprocess
    if pre.kind != "image":
        raise CliError(f"{model_path}: the model was not learned from images (its preprocessing is {pre.to_json()})")
    bar = None if args.quiet else ProgressBar("reading")
    try:
        X = _core.load_images([str(f) for f in files], pre, bar.update if bar else None)
    finally:
        if bar:
            bar.close()
    commands = _read_commands(Path(args.commands), len(files))
    provenance = [(images.name, i) for i in range(len(files))]
    t0 = time.perf_counter()
    r = mlr.Recognizer(e, inputs=X, outputs=commands, provenance=provenance, rule=args.rule,
                       novelty_threshold=None if args.novelty_threshold < 0 else args.novelty_threshold)
    out = Path(args.out) if args.out else model_path.with_suffix(".mlr")
    print(f"indexed {len(files)} frames with {commands.shape[1]} command values each in "
          f"{time.perf_counter() - t0:.2f} s (rule {r.rule}, novelty reference "
          f"{'none: the gate is off' if r.novelty_reference is None else f'{r.novelty_reference:.4g}'})")
    if out.suffix == ".idx":  # the memory index alone, for an eigenspace kept apart
        r.save(str(out))
        print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
        print(f"next: mlr-recognize --model {model_path} --index {out} {files[len(files) // 2]}")
        return 0
    card = {"images": str(images.resolve()), "commands": str(Path(args.commands).resolve()),
            "samples": len(files), "outputs": ["command"]}
    Model.from_recognizer(r, card).save(out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB: the eigenspace and the memory index of {len(files)} frames)")
    print(f"next: mlr-recognize --model {out} {files[len(files) // 2]}")
    return 0


def _load_model(path: Path, n_samples: Optional[int] = None):
    """(eigenspace, Model or None): a model file, the three-file layout, an eigenspace
    file alone, or a cv::PCA file."""
    if path.suffix == ".xml":
        return mlr.Eigenspace.from_opencv(str(path), n_samples=n_samples), None
    if _core.Model.file_kind(str(path)) == "eigenspace" and not path.with_suffix(".idx").is_file():
        return mlr.Eigenspace.load(str(path)), None
    model = Model.load(path)
    return model.eigenspace, model


def cmd_info(args: argparse.Namespace) -> int:
    path = Path(args.model)
    e, model = _load_model(path, args.n_samples)
    print(f"{path}: {model!r}" if model is not None else f"{path}: {e!r}")
    print(describe(e, limit=args.limit))
    if model is not None:
        card = model.card
        print(f"  memory            {len(model)} samples -> {', '.join(card.get('outputs') or ['?'])} "
              f"(rule {model.recognizer.rule}, novelty threshold {model.recognizer.novelty_threshold})")
        if card.get("memory"):
            print(f"  learned from      {card['memory']} ({card.get('recordings')} recordings"
                  + (f", {card['env']}" if card.get("env") else "") + ")")
    return 0


def cmd_convert(args: argparse.Namespace) -> int:
    """Between cv::PCA FileStorage and mlr's files; a model in the three-file layout
    becomes one file."""
    src, dst = Path(args.input), Path(args.output)
    e, model = _load_model(src, args.n_samples)
    if dst.suffix in (".xml", ".yml", ".yaml", ".json"):
        e.to_opencv(str(dst))
        print(f"wrote {dst} ({e.n_components} components of {e.n_features} features; the eigenspace alone)")
    elif model is not None:
        model.save(dst)
        print(f"wrote {dst} (one file: {e.n_components} components of {e.n_features} features, "
              f"{len(model)} samples in the memory index, the card)")
    else:
        e.save(str(dst))
        print(f"wrote {dst} ({e.n_components} components of {e.n_features} features)")
    return 0


def add_learn_parsers(sub) -> None:
    """learn, example, info, index and convert."""
    learn = sub.add_parser("learn", help="learn an eigenspace from a folder of images or a .npy file")
    learn.add_argument("input", help="a memory root (recordings), a folder of images (sorted by name), "
                       "or a .npy array (t, d) or (t, h, w[, c])")
    learn.add_argument("-o", "--out", help="model file to write (.mlr; .xml writes cv::PCA's layout); "
                       "default: model.mlr beside the input")
    learn.add_argument("-n", "--n-components", type=int, help="components to keep (exactly)")
    learn.add_argument("-r", "--retained-variance", type=float,
                       help="keep components until this fraction of the variance (memories, by default: 0.95 "
                            "with at most 20 components, or every component up to 20 for numeric inputs alone)")
    learn.add_argument("-m", "--max-components", type=int,
                       help="with --retained-variance: at most this many components, whichever comes first")
    learn.add_argument("--method", choices=["auto", "exact", "randomized"], default="auto")
    learn.add_argument("--resize", type=size, metavar="HxW",
                       help="resize images to HEIGHTxWIDTH first (memories: by default reduced to at most "
                            "300 pixels with their aspect, 120x160 -> 15x20)")
    learn.add_argument("--crop", type=crop, metavar="TOP,LEFT,HEIGHT,WIDTH",
                       help="memory roots: read only this rectangle of each image (before gray and resize)")
    learn.add_argument("--normalize", action="store_true",
                       help="memory roots: standardise each image's channels per sample (light level and colour "
                            "cancel; see docs/experiments.md)")
    learn.add_argument("--watch", metavar="CHANNELS",
                       help="memory roots: numeric channels to watch, e.g. ir: the policy stops where they read "
                            "far from what the recognised memory holds (mlr.watch)")
    learn.add_argument("--watch-threshold", type=float, default=WATCH_THRESHOLD, metavar="T",
                       help=f"the watch's alarm, in its references (default {WATCH_THRESHOLD:g})")
    learn.add_argument("--watch-steps", type=int, default=WATCH_STEPS, metavar="N",
                       help=f"steps in a row above the alarm before the policy stops (default {WATCH_STEPS})")
    learn.add_argument("--watch-clearance", type=float, default=float("inf"), metavar="D",
                       help="stop only once the value furthest off also reads below D, in its units (the rangers' "
                            "metres: the forklift stops near what it did not expect; default inf: wherever)")
    learn.add_argument("--color", action="store_true", help="keep colour (folders are made gray by default)")
    learn.add_argument("--gray", action="store_true", help="convert .npy colour images to gray")
    learn.add_argument("--memory-limit", metavar="SIZE",
                       help="learn out of core within SIZE of working memory (1GB, 512MiB): a memory's input "
                            "cache or a .npy of uint8 rows is read a chunk at a time")
    learn.add_argument("--seed", type=int, default=0)
    learn.add_argument("--threads", type=int, default=0, help="threads to use (default: all cores)")
    learn.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    learn.add_argument("--inputs", type=inputs, metavar="CH[:W],...",
                       help="memory roots: the channels learned from, with weights, e.g. camera,ir:0.3,pose:0.05 "
                            "or ir,pose (default: the image channels, else every numeric one but the outputs); "
                            "a mix is fused, each channel scaled to unit variance, then weighted")
    learn.add_argument("--channel", help="memory roots: the image channel to learn from (the same as --inputs CH)")
    learn.add_argument("--fuse", type=fusion, metavar="CH[:W],...",
                       help="memory roots: the image channel fused with these numeric channels "
                            "(the same as --inputs IMAGE,CH:W,...; image:W weights the camera)")
    learn.add_argument("--outputs", help="memory roots: the channel to recognise (default action, else command)")
    learn.add_argument("--rule", default="vote", help="memory roots: the index's consensus rule (default vote)")
    learn.add_argument("--novelty-threshold", type=float, default=3.0,
                       help="memory roots: the index's novelty gate (default 3.0; negative: no gate)")
    learn.set_defaults(run=cmd_learn)

    example = sub.add_parser("example", help="write a generated example dataset (a corridor drive)")
    example.add_argument("dir", nargs="?", default="mlr-example", help="output folder (default mlr-example)")
    example.add_argument("--frames", type=int, default=240)
    example.add_argument("--size", type=size, default=(72, 96), metavar="HxW")
    example.add_argument("--seed", type=int, default=0)
    example.set_defaults(run=cmd_example)

    info = sub.add_parser("info", help="describe a model file (.mlr, or cv::PCA .xml)")
    info.add_argument("model")
    info.add_argument("--n-samples", type=int, help="for cv::PCA files that do not record it")
    info.add_argument("--limit", type=int, default=8, help="components to list")
    info.set_defaults(run=cmd_info)

    index = sub.add_parser("index", help="add the memory of a folder of frames and their commands to a model")
    index.add_argument("model", help="the model the frames are projected with")
    index.add_argument("images", help="the folder of frames (sorted by name)")
    index.add_argument("--commands", required=True,
                       help="CSV with a header and one row of commands per frame (a first 'frame' column is dropped)")
    index.add_argument("-o", "--out", help="the model file to write, eigenspace and memory index in one (default: "
                       "the model itself, as .mlr); a .idx name writes the memory index alone")
    index.add_argument("--rule", default="vote", help="consensus rule: vote, agree, agree:..., or a metric")
    index.add_argument("--novelty-threshold", type=float, default=3.0,
                       help="novelty above which the safe command is given (negative: no gate)")
    index.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    index.set_defaults(run=cmd_index)

    convert = sub.add_parser("convert", help="convert a model between .mlr and cv::PCA FileStorage (.xml); "
                             "a model in the three-file layout (.mlr, .idx, .json) becomes one file")
    convert.add_argument("input")
    convert.add_argument("output")
    convert.add_argument("--n-samples", type=int, help="for cv::PCA files that do not record it")
    convert.set_defaults(run=cmd_convert)
