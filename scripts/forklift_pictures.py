"""Writes two pictures of the forklift simulation, so that a person can see the world:
the camera at the start of the route (the paper's 900 x 700) and the hall from above
with the route, the zones, the pallets and the forklift.

    python scripts/forklift_pictures.py [--out docs/images] [--seed 0]
"""

import argparse
from pathlib import Path

import mlr
from mlr.envs import ForkliftEnv


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs" / "images"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--map-size", type=int, default=800)
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = ForkliftEnv(preset="paper")
    obs, _ = env.reset(seed=args.seed)
    mlr.write_image(str(out / "forklift_camera.png"), obs["camera"])
    mlr.write_image(str(out / "forklift_map.png"), env.render_map(args.map_size, args.map_size))
    print(f"wrote {out / 'forklift_camera.png'} and {out / 'forklift_map.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
