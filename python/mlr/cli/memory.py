"""`mlr memory ls | info | check | repair | import-seed | export-seed`: recordings from
the command line."""

from __future__ import annotations

import argparse
import datetime
import os
from pathlib import Path
from typing import List, Tuple

import mlr
from mlr import _core
from mlr.cli.args import CliError
from mlr._progress import ProgressBar
from mlr.seed_layout import export_seed, import_seed, seed_recordings


def _is_recording(path: Path) -> bool:
    return (path / "recording.json").is_file()


def _recordings(path: Path) -> Tuple[List[Path], List[str]]:
    """The recordings at path (itself, or the folders under it) and what was skipped."""
    if not path.exists():
        raise CliError(f"{path}: no such folder")
    if not path.is_dir():
        raise CliError(f"{path}: expected a recording folder or a folder of recordings")
    if _is_recording(path):
        return [path], []
    memory = mlr.Memory.open(path)
    return [r.path for r in memory.recordings], memory.skipped


def _folder_bytes(path: Path) -> int:
    total = 0
    for dirpath, _, files in os.walk(path):
        for f in files:
            try:
                total += os.lstat(os.path.join(dirpath, f)).st_size
            except OSError:
                pass
    return total


def _megabytes(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e5 else f"{n / 1e3:.1f} kB"


def _shape(channel: mlr.Channel) -> str:
    return " x ".join(str(s) for s in channel.shape)


def _span(time_stamps) -> str:
    if len(time_stamps) < 2:
        return "-"
    return f"{time_stamps[-1] - time_stamps[0]:.1f} s"


def _print_skipped(skipped: List[str]) -> None:
    for line in skipped:
        print(f"  skipped (not a recording): {line}")


def cmd_ls(args: argparse.Namespace) -> int:
    paths, skipped = _recordings(Path(args.root))
    rows = []
    for path in paths:
        try:
            r = mlr.Recording.open(path)
        except (ValueError, OSError) as e:
            rows.append((path.name, "-", "-", "-", f"unreadable: {e}"))
            continue
        images = [c for c in r.schema.channels if c.kind == "image"]
        shown = ", ".join(f"{c.name} {_shape(c)}" for c in images) or "no images"
        issues = r.issues
        rows.append((r.label, str(len(r)), _span(r.time_stamps), shown,
                     f"{len(issues)} issue(s)" if issues else "ok"))
    header = ("recording", "samples", "span", "images", "journal")
    widths = [max(len(h), *(len(row[k]) for row in rows)) if rows else len(h) for k, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip())
    for row in rows:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths)).rstrip())
    total = sum(int(row[1]) for row in rows if row[1].isdigit())
    print(f"{len(rows)} recording(s), {total} samples")
    _print_skipped(skipped)
    return 0


def _describe_recording(path: Path) -> None:
    r = mlr.Recording.open(path)
    info = r.info
    stamps = r.time_stamps
    print(f"{path}")
    print(f"  label       {info['label']}")
    print(f"  created     {info['created']}")
    print(f"  source      {info['source'] or '-'}")
    print(f"  rate        {info['rate_hz']:g} Hz" if info["rate_hz"] else "  rate        -")
    print(f"  samples     {len(r)}")
    if len(stamps):
        first = stamps[0]
        when = (datetime.datetime.fromtimestamp(first, datetime.timezone.utc).isoformat(timespec="seconds")
                if first > 1e8 else f"{first:g} s")
        print(f"  time        from {when}, span {_span(stamps)}")
    print(f"  on disk     {_megabytes(_folder_bytes(path))}")
    print("  channels")
    for c in r.schema.channels:
        detail = f"{c.kind:7s} {c.dtype:7s} {_shape(c):>13s}"
        if c.unit:
            detail += f"  [{c.unit}]"
        if c.labels:
            detail += f"  ({', '.join(c.labels)})"
        print(f"    {c.name:12s} {detail}")
    for issue in r.issues:
        print(f"  {issue.kind}: {issue.message}")


def cmd_info(args: argparse.Namespace) -> int:
    path = Path(args.path)
    paths, skipped = _recordings(path)
    if not paths:
        raise CliError(f"{path}: no recordings here")
    for k, p in enumerate(paths):
        if k:
            print()
        _describe_recording(p)
    if len(paths) > 1 or skipped:
        print()
        print(f"{len(paths)} recording(s) under {path}")
        _print_skipped(skipped)
    return 0


_REMOVABLE = {"torn tail", "orphan file"}


def _check(paths: List[Path], quiet: bool) -> List[Tuple[Path, list]]:
    bar = None if quiet else ProgressBar("checking")
    found = []
    try:
        for k, path in enumerate(paths):
            found.append((path, mlr.Recording.open(path).check()))
            if bar:
                bar.update((k + 1) / len(paths))
    finally:
        if bar:
            bar.close()
    return found


def cmd_check(args: argparse.Namespace) -> int:
    paths, skipped = _recordings(Path(args.root))
    problems = 0
    samples = 0
    for path, issues in _check(paths, args.quiet):
        samples += len(mlr.Recording.open(path))
        if not issues:
            print(f"{path.name}: ok")
            continue
        problems += len(issues)
        print(f"{path.name}: {len(issues)} issue(s)")
        for issue in issues:
            fix = "repair removes it" if issue.kind in _REMOVABLE else "reported, not removed"
            print(f"  {issue.kind} ({fix}): {issue.message}")
    _print_skipped(skipped)
    print(f"checked {len(paths)} recording(s), {samples} samples: "
          + ("no issues" if not problems else f"{problems} issue(s)"))
    return 1 if problems else 0


def cmd_repair(args: argparse.Namespace) -> int:
    paths, skipped = _recordings(Path(args.root))
    removed_total = 0
    left_total = 0
    for path in paths:
        if args.dry_run:
            removed = [i for i in mlr.Recording.open(path).check() if i.kind in _REMOVABLE]
        else:
            removed = list(_core.repair_recording(str(path)))
        # what repair leaves: corrupt records and damaged or missing images
        left = [i for i in mlr.Recording.open(path).check() if not (args.dry_run and i.kind in _REMOVABLE)]
        if not removed and not left:
            print(f"{path.name}: nothing to repair")
            continue
        verb = "would remove" if args.dry_run else "removed"
        for issue in removed:
            print(f"{path.name}: {verb} {issue.kind}: {issue.message}")
        for issue in left:
            print(f"{path.name}: left {issue.kind} (repair does not remove it): {issue.message}")
        removed_total += len(removed)
        left_total += len(left)
    _print_skipped(skipped)
    verb = "would remove" if args.dry_run else "removed"
    print(f"{verb} {removed_total} item(s) in {len(paths)} recording(s); {left_total} issue(s) left")
    return 1 if left_total else 0


def cmd_import_seed(args: argparse.Namespace) -> int:
    sources = seed_recordings(Path(args.source))
    if not sources:
        raise CliError(f"{args.source}: no seed-layout recordings (folders of data_*.xml files)")
    imported = 0
    skipped_samples = 0
    for source in sources:
        report = import_seed(source, args.root, skip_bad=args.skip_bad, dtype=args.dtype, rate_hz=args.rate,
                             progress=not args.quiet)
        imported += report["samples"]
        skipped_samples += len(report["skipped"])
        print(f"{source} -> {report['recording']}: {report['samples']} samples")
        for line in report["skipped"]:
            print(f"  skipped {line}")
    print(f"imported {len(sources)} recording(s), {imported} samples"
          + (f"; {skipped_samples} bad sample(s) skipped" if skipped_samples else ""))
    return 0


def cmd_export_seed(args: argparse.Namespace) -> int:
    paths, skipped = _recordings(Path(args.source))
    if not paths:
        raise CliError(f"{args.source}: no recordings here")
    samples = 0
    for path in paths:
        out = export_seed(path, args.dest, progress=not args.quiet)
        n = len(mlr.Recording.open(path))
        samples += n
        print(f"{path} -> {out}: {n} samples")
    _print_skipped(skipped)
    print(f"exported {len(paths)} recording(s), {samples} samples")
    return 0


def add_memory_parser(sub) -> None:
    memory = sub.add_parser("memory", help="list, check, repair, import and export recordings")
    verbs = memory.add_subparsers(dest="verb", required=True, metavar="VERB")

    ls = verbs.add_parser("ls", help="the recordings under a root, a line each")
    ls.add_argument("root")
    ls.set_defaults(run=cmd_ls)

    info = verbs.add_parser("info", help="a recording's metadata and channels (or every one under a root)")
    info.add_argument("path")
    info.set_defaults(run=cmd_info)

    check = verbs.add_parser("check", help="verify journals and images; exit status 1 if anything is wrong")
    check.add_argument("root", help="a recording or a folder of recordings")
    check.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    check.set_defaults(run=cmd_check)

    repair = verbs.add_parser("repair", help="remove torn journal tails, orphan images and temporary files")
    repair.add_argument("root", help="a recording or a folder of recordings")
    repair.add_argument("-n", "--dry-run", action="store_true", help="say what would be removed, remove nothing")
    repair.set_defaults(run=cmd_repair)

    imp = verbs.add_parser("import-seed", help="import the seed's layout (data_%%04d.xml + camera_images/)")
    imp.add_argument("source", help="a seed-layout recording folder, or a folder of them")
    imp.add_argument("root", help="the memory root to write native recordings into")
    imp.add_argument("--skip-bad", action="store_true",
                     help="skip (and list) samples whose file or image is bad; default: stop at the first")
    imp.add_argument("--dtype", choices=["float64", "float32"], default="float64",
                     help="numeric channels' dtype (float64 keeps the files' values exactly)")
    imp.add_argument("--rate", type=float, default=1.0,
                     help="nominal sample rate in Hz: time stamp = data_index / rate (default 1, the paper's)")
    imp.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    imp.set_defaults(run=cmd_import_seed)

    exp = verbs.add_parser("export-seed", help="write recordings in the seed's layout")
    exp.add_argument("source", help="a recording or a folder of recordings")
    exp.add_argument("dest", help="the folder to write DEST/<label>/ into")
    exp.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    exp.set_defaults(run=cmd_export_seed)
