"""HDF5 demonstrations read into a memory: robomimic's files (h5py) and Minari
datasets (minari).

robomimic: ``data/demo_N/obs/<key>`` (N samples each), ``data/demo_N/actions``,
``rewards`` and ``dones``, the environment in ``data.attrs["env_args"]`` and subsets
of the demos in ``mask/<filter key>``. Each demo becomes a recording <file>-<demo>:
each observation key a channel (uint8 (N, H, W, 1 or 3) arrays images, anything else
numbers, flattened per sample), the actions "action", rewards "reward" and dones
"done". robomimic keeps no clock: a sample's time stamp is its index over the rate
(the environment's control_freq where env_args has one, else ``rate_hz``).

Minari: each episode of a dataset (an id under MINARI_DATASETS_PATH, or its folder)
becomes a recording <dataset>-ep<N>: the observation (a Box: "observation"; a Dict:
a channel per key) at each step before the action taken, the action "action", the
reward "reward", terminations and truncations. The episode's last observation, which
no action follows, is left out.

libhdf5 parses a file's structure in C, and a damaged or crafted file can make it crash
or loop forever (seen by the fuzzer: an attribute whose read never returns). So before
mlr reads a robomimic file (or a Minari dataset's), a child process reads its structure first: every group,
every attribute, every dataset's shape, type and first element. A child killed by a
signal, or still reading after PROBE_TIMEOUT_S, is a FormatError, and this process never
opens the file.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path
from typing import Dict, Iterator, Optional, Sequence, Tuple, Union

import numpy as np

from mlr import _core
from mlr.interop.staging import (Episode, RequestError, channel_dtype, convert, positive_rate, safe_label,
                                 write_episodes)

_PathLike = Union[str, "os.PathLike[str]"]

DEFAULT_RATE_HZ = 20.0  # robosuite's default control frequency
PROBE_TIMEOUT_S = 60.0  # a file's structure is small: seconds even for a file of many GB

# what the child reads: the structure libhdf5 parses (object headers, links, attributes,
# types, the chunk index through each dataset's first element), not the bulk of the data.
# A Python error on one object is left for the importer's own read to report; the walk
# goes on, through at most 32 levels and 100,000 objects (soft links can make cycles).
_PROBE = """
import sys
sys.path = [p for p in sys.path if p not in ("", ".")]  # nothing in the current folder shadows h5py
import h5py
seen = 0
def walk(obj, depth):
    global seen
    seen += 1
    if depth > 32 or seen > 100000:
        return
    for key in list(obj.attrs):
        try:
            obj.attrs[key]
        except Exception:
            pass
    if isinstance(obj, h5py.Dataset):
        try:
            if obj.size:
                obj[(0,) * obj.ndim] if obj.ndim else obj[()]
        except Exception:
            pass
    elif isinstance(obj, h5py.Group):
        for key in list(obj):
            try:
                child = obj[key]
            except Exception:
                continue
            walk(child, depth + 1)
with h5py.File(sys.argv[1], "r") as f:
    walk(f, 0)
"""


def _probe(path: Path) -> None:
    """Reads the file's structure in a child process first (see the module's docstring);
    raises FormatError if libhdf5 crashed or hung there. A child that could not open the
    file at all leaves that for this process's own open to report."""
    try:
        child = subprocess.run([sys.executable, "-c", _PROBE, str(path)], stdin=subprocess.DEVNULL,
                               capture_output=True, timeout=PROBE_TIMEOUT_S, check=False)
    except subprocess.TimeoutExpired:
        raise _core.FormatError(f"{path}: libhdf5 was still reading its structure after {PROBE_TIMEOUT_S:g} s "
                                "(mlr.interop.hdf5.PROBE_TIMEOUT_S): a damaged or crafted file, or one whose "
                                "structure is larger than that limit allows for") from None
    if child.returncode < 0:
        try:
            name = signal.Signals(-child.returncode).name
        except ValueError:
            name = f"signal {-child.returncode}"
        raise _core.FormatError(f"{path}: libhdf5 crashed reading its structure ({name}; a damaged or crafted file, "
                                "unless something else killed the reading process)")


def _h5py():
    try:
        import h5py
    except ImportError:
        raise ImportError("mlr: HDF5 files need h5py: pip install 'mlr[hdf5]'") from None
    return h5py


def _is_image(array_shape: Tuple[int, ...], dtype) -> bool:
    return np.dtype(dtype) == np.uint8 and len(array_shape) == 4 and array_shape[-1] in (1, 3) \
        and array_shape[1] >= 2 and array_shape[2] >= 2


def _channel(name: str, shape: Tuple[int, ...], dtype, where: str) -> _core.Channel:
    """The channel of an array of per-sample values (N, ...)."""
    if len(shape) < 1:
        raise _core.FormatError(f"{where}: a single value, not one per sample")
    if _is_image(shape, dtype):
        return _core.Channel.image(name, int(shape[1]), int(shape[2]), int(shape[3]))
    return _core.Channel.numeric(name, [int(np.prod(shape[1:], dtype=np.int64)) or 1], channel_dtype(dtype, where))


def _values(array: np.ndarray, channel: _core.Channel, where: str) -> np.ndarray:
    """The per-sample values as the channel stores them: (n, size), or images as they are."""
    array = np.asarray(array)
    if array.ndim < 1:
        raise _core.FormatError(f"{where}: a single value, not one per sample")
    if channel.kind == "image":
        if array.dtype != np.uint8 or array.shape[1:] != tuple(channel.shape):
            raise _core.FormatError(f"{where}: images {array.dtype} {array.shape[1:]}, the first demo's are uint8 "
                                    f"{tuple(channel.shape)}")
        return array
    flat = array.reshape(len(array), -1)
    if flat.shape[1] != channel.size:
        raise _core.FormatError(f"{where}: {flat.shape[1]} values per sample, the first demo's have {channel.size}")
    out = convert(flat, channel.dtype, where)
    return out


# ---- robomimic ----

def _demo_number(name: str) -> int:
    match = re.fullmatch(r"demo_(\d+)", name)
    return int(match.group(1)) if match else -1


def import_robomimic(source: _PathLike, root: _PathLike, *, demos: Optional[Sequence[str]] = None,
                     filter_key: Optional[str] = None, obs: Optional[Sequence[str]] = None,
                     rate_hz: Optional[float] = None, label: Optional[str] = None, progress: bool = False) -> dict:
    """Imports a robomimic HDF5 file's demos into the memory at root, one recording each,
    all of them or none. demos: their names ("demo_3") or numbers; filter_key: the
    demos of mask/<filter_key> (e.g. "train"); obs: only these observation keys. Raises
    FileNotFoundError, mlr.FormatError naming the file and the dataset that is wrong
    (a file cut short, shapes or dtypes that disagree, a raw file with no obs), and
    ValueError for demos or keys that are not there; the memory is left as it was."""
    path = Path(source)
    if rate_hz is not None:
        rate_hz = positive_rate(rate_hz, "import hdf5")
    try:
        return _robomimic(path, root, demos, filter_key, obs, rate_hz, label, progress)
    except (_core.FormatError, FileNotFoundError, FileExistsError, ImportError):
        raise
    except RequestError:  # a demo or key asked for that is not there
        raise
    except ValueError as e:  # h5py's own, on a damaged file ("Insufficient precision in available types")
        raise _core.FormatError(f"{path}: not robomimic's layout (ValueError: {e})") from None
    except (TypeError, KeyError, AttributeError, IndexError, OverflowError, OSError, RecursionError,
            RuntimeError) as e:  # RuntimeError: h5py on a damaged structure ("bad symbol table node")
        raise _core.FormatError(f"{path}: not robomimic's layout ({type(e).__name__}: {e})") from None


def _robomimic(path: Path, root, demos, filter_key, obs, rate_hz, label, progress) -> dict:
    h5py = _h5py()
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such HDF5 file")
    _probe(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise _core.FormatError(f"{path}: not a readable HDF5 file ({e})") from None
    try:
        if "data" not in f or not isinstance(f["data"], h5py.Group):
            raise _core.FormatError(f"{path}: expected robomimic's layout (a group data/ of demo_N), found "
                                    f"{', '.join(f.keys()) or 'nothing'}")
        data = f["data"]
        names = sorted((k for k in data.keys() if _demo_number(k) >= 0), key=_demo_number)
        if filter_key is not None:
            if "mask" not in f or filter_key not in f["mask"]:
                keys = ", ".join(f["mask"].keys()) if "mask" in f else "none"
                raise RequestError(f"import hdf5: {path} has no filter key {filter_key!r} (it has {keys})")
            chosen = [s.decode() if isinstance(s, bytes) else str(s) for s in f["mask"][filter_key][()]]
        elif demos is not None:
            chosen = []
            for d in demos:
                if isinstance(d, str) and not d.isdigit():
                    chosen.append(d)
                elif isinstance(d, (int, np.integer)) or (isinstance(d, str) and d.isdigit()):
                    chosen.append(f"demo_{int(d)}")
                else:
                    raise RequestError(f"import hdf5: expected demos as names (demo_3) or numbers, got {d!r}")
        else:
            chosen = names
        missing = [d for d in chosen if d not in names]
        if missing:
            raise RequestError(f"import hdf5: {path} has no {missing[0]} (it has {len(names)} demos: "
                             f"{', '.join(names[:5])}{', ...' if len(names) > 5 else ''})")
        chosen = sorted(set(chosen), key=_demo_number)
        try:
            env_args = json.loads(data.attrs.get("env_args", "{}"))
        except (ValueError, TypeError):
            env_args = {}
        kwargs = env_args.get("env_kwargs") if isinstance(env_args, dict) else None
        control = kwargs.get("control_freq") if isinstance(kwargs, dict) else None
        if not (isinstance(control, (int, float)) and not isinstance(control, bool) and 0 < control < 1e6):
            control = None  # none, or not a rate: the default
        rate = float(rate_hz or control or DEFAULT_RATE_HZ)
        first = data[chosen[0]] if chosen else None
        if first is None:
            raise RequestError(f"import hdf5: {path} holds no demos")
        if "obs" not in first:
            raise _core.FormatError(f"{path}: data/{chosen[0]} has no obs group (a raw robosuite file: run "
                                    "robomimic's dataset_states_to_obs.py first)")
        keys = list(obs) if obs is not None else sorted(first["obs"].keys())
        for key in keys:
            if key not in first["obs"]:
                raise RequestError(f"import hdf5: data/{chosen[0]}/obs has no {key!r} (it has "
                                 f"{', '.join(first['obs'].keys())})")
        layout = [(key, f"obs/{key}") for key in keys] + [("action", "actions"), ("reward", "rewards"),
                                                           ("done", "dones")]
        layout = [(name, where) for name, where in layout if where in first]
        channels = [_channel(name, first[where].shape, first[where].dtype, f"{path}: data/{chosen[0]}/{where}")
                    for name, where in layout]
        channels.append(_core.Channel.numeric("frame_index", [1], "int64"))
        base = safe_label(label or path.stem)
        total = 0
        for d in chosen:
            total += int(data[d]["actions"].shape[0]) if "actions" in data[d] else 0

        def samples(demo: str) -> Iterator[Tuple[float, dict]]:
            group = data[demo]
            arrays = {}
            n = None
            for (name, where), channel in zip(layout, channels):
                at = f"{path}: data/{demo}/{where}"
                if where not in group:
                    raise _core.FormatError(f"{at}: missing (the first demo has it)")
                try:
                    array = group[where][()]
                except (OSError, KeyError, ValueError) as e:
                    raise _core.FormatError(f"{at}: unreadable ({e})") from None
                if n is None:
                    n = len(array)
                if len(array) != n:
                    raise _core.FormatError(f"{at}: {len(array)} samples, data/{demo}/{layout[0][1]} has {n}")
                arrays[name] = _values(array, channel, at)
            declared = group.attrs.get("num_samples")
            if declared is not None and int(declared) != n:
                raise _core.FormatError(f"{path}: data/{demo}: num_samples says {int(declared)}, the arrays hold {n}")
            for i in range(n or 0):
                values = {name: arrays[name][i] for name, _ in layout}
                values["frame_index"] = np.asarray([i], np.int64)
                yield i / rate, values

        episodes = (Episode(f"{base}-{d}", channels, samples(d),
                            {"format": "robomimic", "file": str(path.resolve()), "demo": d,
                             "env_args": env_args if isinstance(env_args, dict) else None,
                             "filter_key": filter_key}, rate_hz=rate) for d in chosen)
        return write_episodes(root, episodes, what=path.name, total=total, labels=[f"{base}-{d}" for d in chosen],
                              progress=progress)
    finally:
        f.close()


# ---- Minari ----

def _minari_dataset(source: _PathLike):
    try:
        import minari
        from minari.dataset.minari_dataset import MinariDataset
    except ImportError:
        raise ImportError("mlr: Minari datasets need minari: pip install 'mlr[hdf5]'") from None
    path = Path(source)
    folder = path / "data" if (path / "data" / "metadata.json").is_file() else path
    given_folder = (folder / "metadata.json").is_file()
    try:
        files = sorted(folder.glob("*.hdf5")) if given_folder else []
        if not given_folder:  # an id: its folder under MINARI_DATASETS_PATH, as minari 0.5 finds it
            try:
                from minari.storage import get_dataset_path

                files = sorted((Path(get_dataset_path(str(source))) / "data").glob("*.hdf5"))
            except (ImportError, AttributeError):  # another minari's layout: its files are not read first
                pass
        for file in files:
            _probe(file)
        if given_folder:
            return MinariDataset(folder), str(path)
        return minari.load_dataset(str(source)), str(source)
    except FileNotFoundError as e:
        raise FileNotFoundError(f"{source}: no Minari dataset ({e})") from None
    except (ValueError, OSError, KeyError) as e:
        raise _core.FormatError(f"{source}: not a readable Minari dataset ({e})") from None


def import_minari(source: _PathLike, root: _PathLike, *, episodes: Optional[Sequence[int]] = None,
                  rate_hz: float = 1.0, label: Optional[str] = None, progress: bool = False) -> dict:
    """Imports a Minari dataset (its id, as minari.load_dataset finds it, or its folder)
    into the memory at root, one recording per episode, all of them or none. A sample's
    time stamp is its step over ``rate_hz``. Raises FileNotFoundError, mlr.FormatError
    naming the dataset and episode for anything unreadable (a data file cut short), and
    ValueError for episodes that are not there; the memory is left as it was."""
    rate_hz = positive_rate(rate_hz, "import hdf5")
    dataset, name = _minari_dataset(source)
    indices = [int(i) for i in dataset.episode_indices]
    chosen = indices if episodes is None else [int(e) for e in episodes]
    missing = sorted(set(chosen) - set(indices))
    if missing:
        raise RequestError(f"import hdf5: Minari dataset {name} has no episode {missing[0]} (it has {len(indices)})")
    dataset_id = str(getattr(dataset.spec, "dataset_id", "") or Path(name).name)
    base = safe_label(label or dataset_id.replace("/", "-"))
    total = int(dataset.total_steps) if episodes is None else None

    def read(index: int):
        try:
            return next(iter(dataset.iterate_episodes([index])))
        except (OSError, KeyError, ValueError, RuntimeError) as e:
            raise _core.FormatError(f"Minari dataset {name}: episode {index} is unreadable ({e})") from None

    def columns(episode) -> Dict[str, np.ndarray]:
        n = len(episode.actions)
        out: Dict[str, np.ndarray] = {}
        observations = episode.observations
        if isinstance(observations, dict):
            for key in sorted(observations):
                value = observations[key]
                if isinstance(value, dict):
                    raise _core.FormatError(f"Minari dataset {name}: observation {key!r} is nested; mlr reads "
                                            "Box and Dict-of-Box observations")
                out[key] = np.asarray(value)[:n]
        else:
            out["observation"] = np.asarray(observations)[:n]
        out["action"] = np.asarray(episode.actions).reshape(n, -1) if np.asarray(episode.actions).ndim == 1 \
            else np.asarray(episode.actions)
        out["reward"] = np.asarray(episode.rewards, np.float64).reshape(n, 1)
        out["terminated"] = np.asarray(episode.terminations, np.uint8).reshape(n, 1)
        out["truncated"] = np.asarray(episode.truncations, np.uint8).reshape(n, 1)
        for key, value in out.items():
            if len(value) != n:
                raise _core.FormatError(f"Minari dataset {name}: episode {episode.id}: {key} has {len(value)} steps, "
                                        f"the actions {n}")
        return out

    first = columns(read(chosen[0])) if chosen else None
    if first is None:
        raise RequestError(f"import hdf5: Minari dataset {name} holds no episodes")
    channels = [_channel(key, value.shape, value.dtype, f"Minari dataset {name}: {key}") for key, value in first.items()]
    channels.append(_core.Channel.numeric("frame_index", [1], "int64"))

    def samples(index: int) -> Iterator[Tuple[float, dict]]:
        episode = read(index)
        data = columns(episode)
        if list(data) != list(first) or any(data[c.name].shape[1:] != first[c.name].shape[1:] for c in channels[:-1]):
            raise _core.FormatError(f"Minari dataset {name}: episode {index} has other observations than episode "
                                    f"{chosen[0]}")
        converted = {c.name: _values(data[c.name], c, f"Minari dataset {name}: episode {index}: {c.name}")
                     for c in channels[:-1]}
        for i in range(len(episode.actions)):
            values = {key: converted[key][i] for key in converted}
            values["frame_index"] = np.asarray([i], np.int64)
            yield i / rate_hz, values

    episodes_out = (Episode(f"{base}-ep{i:06d}", channels, samples(i),
                            {"format": "minari", "dataset": name, "dataset_id": dataset_id, "episode": i},
                            rate_hz=rate_hz) for i in chosen)
    return write_episodes(root, episodes_out, what=Path(name).name, total=total,
                          labels=[f"{base}-ep{i:06d}" for i in chosen], progress=progress)


def import_hdf5(source: _PathLike, root: _PathLike, **options) -> dict:
    """robomimic for an HDF5 file, Minari for a dataset's folder or id (see each)."""
    path = Path(source)
    robomimic = path.is_file()
    allowed = {"demos", "filter_key", "obs", "rate_hz", "label", "progress"} if robomimic else \
        {"episodes", "rate_hz", "label", "progress"}
    given = {k: v for k, v in options.items() if v is not None}
    wrong = sorted(set(given) - allowed)
    if wrong:
        raise RequestError(f"import hdf5: {wrong[0]} does not apply to {'a robomimic file' if robomimic else 'Minari'} "
                         f"(it takes {', '.join(sorted(allowed))})")
    return (import_robomimic if robomimic else import_minari)(source, root, **given)
