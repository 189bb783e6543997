"""`mlr teach`: the browser teaching station (mlr.teach) from the command line."""

from __future__ import annotations

import argparse
import sys

from mlr.cli.args import CliError, size

LOOPBACK = ("127.0.0.1", "::1", "localhost")


def add_teach_parser(sub) -> None:
    p = sub.add_parser(
        "teach", help="drive the forklift from a web page, record, learn, watch the model drive and correct it",
        description="Serves a local web page: drive mlr/Forklift-v0 by keyboard, on-screen joystick or gamepad "
                    "and record into MEMORY; learn a model from the page; let it drive by recognition, see what "
                    "it recognised and why, and take over to record corrections. Open the printed address in "
                    "a browser.")
    p.add_argument("memory", metavar="MEMORY", help="the memory root recordings and corrections go into")
    p.add_argument("--model", help="a model to drive with from the start (default: learn one from the page)")
    p.add_argument("--save-model", metavar="PATH", help="where a model learned from the page goes "
                                                        "(default: MEMORY.mlr beside the memory)")
    p.add_argument("--task", choices=["route", "pallet"], default="route", help="the forklift's task (route)")
    p.add_argument("--size", type=size, default=(120, 160), metavar="HxW",
                   help="camera size HEIGHTxWIDTH (default 120x160; the paper's is 700x900)")
    p.add_argument("--seed", type=int, default=0, help="the first episode's seed (0)")
    p.add_argument("--control-hz", type=float, default=10.0, help="control rate (10 Hz, the paper's)")
    p.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="the recording rate (default: every control step; the paper recorded at 1 Hz)")
    p.add_argument("--jpeg-quality", type=int, default=80, help="the camera stream's JPEG quality (80)")
    p.add_argument("--host", default="127.0.0.1", help="the address to listen on (127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8765, help="the port (8765; 0: any free port)")
    p.add_argument("--allow-remote", action="store_true",
                   help="needed with a --host other than loopback: anyone who reaches it can drive")
    p.add_argument("--idle-exit", type=float, default=None, metavar="SECONDS",
                   help="stop once no page has been open for this long (default: run until interrupted)")
    p.set_defaults(run=run_teach)


def run_teach(args) -> int:
    from mlr.teach import Station, serve

    if args.host not in LOOPBACK and not args.allow_remote:
        raise CliError(f"--host {args.host} lets other machines drive the robot: add --allow-remote to mean it")
    if args.host not in LOOPBACK:
        print(f"mlr teach: WARNING: listening on {args.host}: anyone who can reach this port can drive, "
              "record and read the memory (there is no login)", file=sys.stderr)
    if not 0 <= args.port <= 65535:
        raise CliError(f"--port: expected 0 to 65535, got {args.port}")
    if not 1 <= args.jpeg_quality <= 100:
        raise CliError(f"--jpeg-quality: expected 1 to 100, got {args.jpeg_quality}")
    if not args.control_hz > 0 or (args.rate is not None and not args.rate > 0):
        raise CliError("--control-hz and --rate must be positive")
    if args.seed < 0:
        raise CliError(f"--seed: expected >= 0, got {args.seed}")
    station = Station(args.memory, model=args.model, model_path=args.save_model, task=args.task, size=args.size,
                      control_hz=args.control_hz, record_rate_hz=args.rate, seed=args.seed,
                      jpeg_quality=args.jpeg_quality)

    def ready(url: str) -> None:
        print(f"mlr teach: open {url} in a browser (Ctrl-C stops)", flush=True)

    try:
        serve(station, host=args.host, port=args.port, idle_exit_s=args.idle_exit, on_ready=ready)
    except OSError as e:
        raise CliError(f"cannot listen on {args.host}:{args.port}: {e}") from None
    return 0
