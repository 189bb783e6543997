"""mlr import lerobot|rosbag|hdf5 and mlr export lerobot: demonstrations in other
tools' formats (mlr.interop), into a memory and out of one."""

from __future__ import annotations

import argparse
from pathlib import Path

from mlr.cli.args import CliError


def _episodes(text: str):
    """'0,3,5-9' -> [0, 3, 5, 6, 7, 8, 9]."""
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part:
                a, b = (int(v) for v in part.split("-", 1))
                if b < a:
                    raise ValueError
                out.extend(range(a, b + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected episodes as 0,3,5-9, got {text!r}") from None
    return out


def _report(report: dict, source) -> int:
    for path in report["recordings"]:
        print(f"  {path}")
    print(f"imported {len(report['recordings'])} recording(s), {report['samples']} samples from {source}")
    for name in report.get("skipped_features", []):
        print(f"  left out feature {name} (not numeric, not an image)")
    for reason, count in sorted(report.get("dropped", {}).items()):
        print(f"  dropped {count} message(s): {reason}")
    return 0


def cmd_import_lerobot(args: argparse.Namespace) -> int:
    from mlr.interop import import_lerobot

    source = Path(args.source)
    if not source.is_dir():
        raise CliError(f"{source}: expected a LeRobot dataset folder (meta/info.json, data/, videos/)")
    report = import_lerobot(source, args.memory, episodes=args.episodes, label=args.label,
                            tolerance_s=args.tolerance, progress=not args.quiet)
    return _report(report, source)


def cmd_import_rosbag(args: argparse.Namespace) -> int:
    from mlr.interop import import_rosbag

    report = import_rosbag(args.source, args.memory, image=args.image, command=args.command, topics=args.topic,
                           tolerance_s=args.tolerance, rate_hz=args.rate_hz, clock=args.clock, label=args.label,
                           progress=not args.quiet)
    return _report(report, args.source)


def cmd_import_hdf5(args: argparse.Namespace) -> int:
    from mlr.interop import import_hdf5

    demos = None if args.demos is None else [d.strip() for d in args.demos.split(",") if d.strip()]
    report = import_hdf5(args.source, args.memory, demos=demos, filter_key=args.filter_key, episodes=args.episodes,
                         obs=None if args.obs is None else [k.strip() for k in args.obs.split(",") if k.strip()],
                         rate_hz=args.rate_hz, label=args.label, progress=not args.quiet)
    return _report(report, args.source)


def cmd_export_lerobot(args: argparse.Namespace) -> int:
    from mlr.interop import export_lerobot

    out = export_lerobot(args.memory, args.dest, fps=args.fps, action=args.action, task=args.task,
                         robot_type=args.robot_type, codec=args.codec, crf=args.crf, version=args.codebase_version,
                         progress=not args.quiet)
    print(f"wrote the LeRobot {args.codebase_version} dataset {out}")
    return 0


def add_interop_parsers(sub) -> None:
    imp = sub.add_parser("import", help="read demonstrations from LeRobot datasets, ROS bags or HDF5 into a memory")
    formats = imp.add_subparsers(dest="verb", required=True, metavar="FORMAT")
    lerobot = formats.add_parser("lerobot", help="a LeRobot dataset folder (v3.0 or v2.1): one recording per episode")
    lerobot.add_argument("source", help="the dataset's folder (holding meta/info.json)")
    lerobot.add_argument("memory", help="the memory root to add the recordings to")
    lerobot.add_argument("--episodes", type=_episodes, help="only these episodes, e.g. 0,3,5-9 (default all)")
    lerobot.add_argument("--label", help="the recordings' name before -ep<N> (default the dataset folder's name)")
    lerobot.add_argument("--tolerance", type=float, default=1e-4, metavar="S",
                         help="how far a video frame's time may be from the frame's (default 1e-4 s, LeRobot's)")
    lerobot.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    lerobot.set_defaults(run=cmd_import_lerobot)

    bag = formats.add_parser("rosbag", help="a ROS 1 bag or a ROS 2 bag (sqlite3, MCAP): one recording, a sample "
                                            "per image")
    bag.add_argument("source", help="a .bag file, a ROS 2 bag folder, or a .mcap / .db3 file")
    bag.add_argument("memory", help="the memory root to add the recording to")
    bag.add_argument("--image", required=True, metavar="TOPIC", help="the image topic (Image or CompressedImage)")
    bag.add_argument("--command", metavar="TOPIC[:FIELD,...]",
                     help="the topic recorded as 'action' (a Twist: linear.x, angular.z), or its named fields")
    bag.add_argument("--topic", action="append", default=[], metavar="NAME=TOPIC[:FIELD,...]",
                     help="another channel, e.g. ir=/range or pose=/odom (repeatable)")
    bag.add_argument("--tolerance", type=float, default=0.05, metavar="S",
                     help="how far in time a message may be from its image (default 0.05 s)")
    bag.add_argument("--rate-hz", type=float, help="keep the first image at or after each tick of this rate")
    bag.add_argument("--clock", choices=["header", "bag"], default="header",
                     help="messages' time: their header stamp where they have one (default), or the bag's")
    bag.add_argument("--label", help="the recording's label (default the bag's name)")
    bag.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    bag.set_defaults(run=cmd_import_rosbag)

    hdf5 = formats.add_parser("hdf5", help="a robomimic HDF5 file (one recording per demo) or a Minari dataset "
                                           "(its folder or id; one recording per episode)")
    hdf5.add_argument("source", help="a robomimic .hdf5 file, a Minari dataset folder, or a Minari dataset id")
    hdf5.add_argument("memory", help="the memory root to add the recordings to")
    hdf5.add_argument("--demos", help="robomimic: only these demos, e.g. demo_0,demo_3 or 0,3")
    hdf5.add_argument("--filter-key", help="robomimic: the demos of mask/KEY, e.g. train")
    hdf5.add_argument("--obs", help="robomimic: only these observation keys, comma-separated")
    hdf5.add_argument("--episodes", type=_episodes, help="Minari: only these episodes, e.g. 0,3,5-9")
    hdf5.add_argument("--rate-hz", type=float,
                      help="the samples' rate for their time stamps (robomimic: default env_args' control_freq, else "
                           "20; Minari: default 1)")
    hdf5.add_argument("--label", help="the recordings' name before -demo_N / -epN")
    hdf5.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    hdf5.set_defaults(run=cmd_import_hdf5)

    exp = sub.add_parser("export", help="write a memory in another tool's format")
    targets = exp.add_subparsers(dest="verb", required=True, metavar="FORMAT")
    lr = targets.add_parser("lerobot", help="a LeRobot dataset (v3.0, or v2.1): one episode per recording, images "
                                            "as video")
    lr.add_argument("memory", help="the memory root")
    lr.add_argument("dest", help="the dataset folder to create (must not exist)")
    lr.add_argument("--fps", type=float, help="frames a second (default: the recordings' rate)")
    lr.add_argument("--action", help="the channel that becomes 'action' (default action, else command)")
    lr.add_argument("--task", default="", help="the task string of every frame (default: the memory's folder name)")
    lr.add_argument("--robot-type", help="info.json's robot_type")
    lr.add_argument("--codec", choices=["av1", "h264"], default="av1", help="video codec (default av1, LeRobot's)")
    lr.add_argument("--crf", type=int, default=30, help="video quality, lower is better (default 30, LeRobot's)")
    lr.add_argument("--codebase-version", choices=["v3.0", "v2.1"], default="v3.0",
                    help="the layout: v3.0 (lerobot >= 0.4, the default) or v2.1 (lerobot <= 0.3.3)")
    lr.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    lr.set_defaults(run=cmd_export_lerobot)
