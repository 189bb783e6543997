"""Damaged recordings: the journal cut at every byte, flipped bytes in its records,
its header and recording.json, missing, replaced and garbage images, foreign files,
and folders where files should be. Each opens or fails with a clear error, reports
what is wrong, and loses nothing silently.

Recordings are opened in a child process (with faulthandler), so that a crash of
the reader fails a test instead of ending the test run.
"""

import hashlib
import json
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import mlr

N = 5  # samples in the recording
H, W = 6, 8
HEADER = 64

# opens the recording at argv[1] once per variant (a list of edits in argv[2], a JSON
# file) and prints one JSON line per variant: what opening, reading, check() and, if
# asked, repair() found; the folder is restored between variants
PROBE = textwrap.dedent(
    r"""
    import faulthandler, hashlib, json, os, sys
    from pathlib import Path
    faulthandler.enable()
    import numpy as np
    import mlr

    path = Path(sys.argv[1])
    variants = json.loads(Path(sys.argv[2]).read_text())

    def error(e):
        return {"error": type(e).__name__, "message": str(e)}

    def issue(i):
        return {"kind": i.kind, "sample": i.sample, "offset": i.offset, "bytes": i.bytes,
                "file": os.path.relpath(i.file, path) if i.file else "", "message": i.message}

    def describe():
        try:
            r = mlr.Recording.open(path)
        except Exception as e:
            return error(e)
        out = {"indices": r.indices.tolist(), "time_stamps": r.time_stamps.tolist(),
               "issues": [issue(i) for i in r.issues], "numeric": {}, "images": {}}
        for c in r.schema.channels:
            if c.kind == "numeric":
                values = r.numeric(c.name).reshape(len(r), c.size)
                out["numeric"][c.name] = [row.tobytes().hex() for row in values]
            else:
                images = []
                for i in range(len(r)):
                    try:
                        images.append(hashlib.sha256(np.ascontiguousarray(r.image(c.name, i))).hexdigest())
                    except Exception as e:
                        images.append(error(e))
                out["images"][c.name] = images
        try:
            out["check"] = [issue(i) for i in r.check()]
        except Exception as e:
            out["check"] = error(e)
        return out

    snapshot = {}
    if any(v.get("edits") for v in variants):
        snapshot = {p: p.read_bytes() for p in path.rglob("*") if p.is_file()}

    def overwrite(p, data):
        # in place: ext4 forces a file truncated to nothing to disk when it is closed
        with open(p, "r+b" if p.exists() else "wb") as f:
            f.write(data)
            f.truncate()

    def restore():
        for p in path.rglob("*"):
            if p.is_file() and p not in snapshot:
                p.unlink()
        for p, data in snapshot.items():
            if not p.exists() or p.read_bytes() != data:
                overwrite(p, data)

    for number, variant in enumerate(variants):
        if variant.get("edits"):
            restore()
            for edit in variant["edits"]:
                target = path / edit["file"]
                data = bytearray(snapshot[target])
                if "truncate" in edit:
                    del data[edit["truncate"]:]
                for offset, mask in edit.get("xor", []):
                    data[offset] ^= mask
                data += bytes.fromhex(edit.get("append", ""))
                overwrite(target, bytes(data))
        found = describe()
        if variant.get("repair") and "error" not in found:
            try:
                found["removed"] = [issue(i) for i in mlr.Recording.open(path).repair()]
            except Exception as e:
                found["removed"] = error(e)
            found["after"] = describe()
            found["journal_bytes"] = (path / "journal.bin").stat().st_size
        if variant.get("memory"):
            try:
                m = mlr.Memory.open(path.parent)
                found["memory"] = {"rows": len(m), "skipped": m.skipped}
            except Exception as e:
                found["memory"] = error(e)
        print(json.dumps(found), flush=True)
    """
)


def probe(path, variants, tmp_path):
    """What the child found for each variant; fails the test if the child died."""
    spec = tmp_path / "variants.json"
    spec.write_text(json.dumps(variants))
    result = subprocess.run([sys.executable, "-c", PROBE, str(path), str(spec)], capture_output=True, text=True,
                            timeout=300, check=False)
    lines = result.stdout.splitlines()
    assert result.returncode == 0, (f"the reader died ({result.returncode}) at variant {len(lines)} of {len(variants)}: "
                                    f"{variants[len(lines)] if len(lines) < len(variants) else ''}\n{result.stderr}")
    assert len(lines) == len(variants)
    return [json.loads(line) for line in lines]


def probe_one(path, tmp_path, **options):
    return probe(path, [options], tmp_path)[0]


# ---- the recording and what it holds ----


def schema():
    return mlr.Schema([mlr.Channel.image("camera", H, W, 3), mlr.Channel.numeric("ir", [8], "float32", "m"),
                       mlr.Channel.numeric("pose", [3], "float64"), mlr.Channel.numeric("step", [], "int64")])


RECORD = 24 + 16 + 8 * 4 + 3 * 8 + 8 + 4  # header, image reference, values, checksum


def sample(i):
    rng = np.random.default_rng(100 + i)
    return {"camera": rng.integers(0, 256, (H, W, 3), dtype=np.uint8), "ir": rng.random(8, dtype=np.float32),
            "pose": rng.normal(0, 5, 3), "step": np.int64(i)}


@pytest.fixture
def rec(tmp_path):
    with mlr.Recording.create(tmp_path / "root", schema(), label="r") as r:
        for i in range(N):
            r.append(time_stamp=10.0 + i, **sample(i))
    path = tmp_path / "root" / "r"
    assert (path / "journal.bin").stat().st_size == HEADER + N * RECORD
    return path


@pytest.fixture
def base(rec, tmp_path):
    """What the intact recording reads as."""
    found = probe_one(rec, tmp_path)
    assert found["indices"] == list(range(N)) and found["issues"] == [] and found["check"] == []
    # and that is what was appended
    assert found["time_stamps"] == [10.0 + i for i in range(N)]
    for name in ("ir", "pose", "step"):
        assert found["numeric"][name] == [np.asarray(sample(i)[name]).tobytes().hex() for i in range(N)]
    assert found["images"]["camera"] == [hashlib.sha256(sample(i)["camera"]).hexdigest() for i in range(N)]
    return found


def image_file(i):
    return f"images/camera/{i:06d}.png"


def orphans(samples):
    return [{"kind": "orphan file", "sample": None, "file": image_file(i)} for i in samples]


def torn(sample_, offset, nbytes):
    return {"kind": "torn tail", "sample": sample_, "offset": offset, "bytes": nbytes, "file": "journal.bin"}


def corrupt(position):
    return {"kind": "corrupt record", "sample": position, "offset": HEADER + position * RECORD, "bytes": RECORD,
            "file": "journal.bin"}


def brief(issues, keys=("kind", "sample", "offset", "bytes", "file")):
    """Issues without their messages (and without the keys an expectation leaves out)."""
    return sorted((tuple(i.get(k) for k in keys) for i in issues), key=repr)


def assert_samples(found, base, keep):
    """found holds exactly the samples `keep` of base, bit for bit."""
    assert found["indices"] == keep
    assert found["time_stamps"] == [base["time_stamps"][i] for i in keep]
    for name, rows in base["numeric"].items():
        assert found["numeric"][name] == [rows[i] for i in keep], name
    for name, images in base["images"].items():
        assert found["images"][name] == [images[i] for i in keep], name


def expected_bad_records(bad):
    """The issues of a journal whose records at positions `bad` fail their checksum:
    those before the last good record are corrupt, those after it the torn tail."""
    good = [p for p in range(N) if p not in bad]
    last = good[-1] if good else -1
    issues = [corrupt(p) for p in sorted(bad) if p < last]
    if last < N - 1:
        issues.append(torn(last + 1, HEADER + (last + 1) * RECORD, (N - 1 - last) * RECORD))
    return good, issues, last + 1


# ---- the journal cut at every byte ----


def test_journal_cut_at_every_byte(rec, base, tmp_path):
    size = HEADER + N * RECORD
    cuts = list(range(size + 1))
    found = probe(rec, [{"edits": [{"file": "journal.bin", "truncate": cut}], "repair": True, "memory": True}
                        for cut in cuts], tmp_path)
    for cut, f in zip(cuts, found):
        if cut < HEADER:
            assert f["error"] == "FormatError" and f"truncated: {cut} bytes, no header" in f["message"], (cut, f)
            assert f["memory"] == {"rows": 0, "skipped": [f"{rec / 'journal.bin'}: truncated: {cut} bytes, no header"]}
            continue
        whole, rest = divmod(cut - HEADER, RECORD)
        assert_samples(f, base, list(range(whole)))
        journal = [torn(whole, HEADER + whole * RECORD, rest)] if rest else []
        assert brief(f["issues"]) == brief(journal), (cut, f["issues"])
        # check() adds the images of the samples cut off: nothing is lost unreported
        assert brief(f["check"], ("kind", "sample", "file")) == brief(journal + orphans(range(whole, N)),
                                                                      ("kind", "sample", "file")), (cut, f["check"])
        # repair removes exactly that, and leaves the whole records
        assert brief(f["removed"]) == brief(f["check"]), cut
        assert f["after"]["check"] == [] and f["after"]["issues"] == []
        assert_samples(f["after"], base, list(range(whole)))
        assert f["journal_bytes"] == HEADER + whole * RECORD
        assert f["memory"] == {"rows": whole, "skipped": []}
    # the messages say what and where
    torn_tail = found[HEADER + 2 * RECORD + 7]["issues"][0]["message"]
    assert torn_tail.startswith("7 bytes after the last complete record (sample 2 was being written)")


# ---- flipped bytes ----


def test_flipped_bytes_in_records(rec, base, tmp_path):
    rng = np.random.default_rng(7)
    variants, bad_sets = [], []
    for trial in range(300):
        positions = rng.choice(N, size=1 + trial % 3, replace=False)
        flips = [[int(HEADER + p * RECORD + rng.integers(RECORD)), int(rng.integers(1, 256))] for p in positions]
        variants.append({"edits": [{"file": "journal.bin", "xor": flips}], "repair": True})
        bad_sets.append({int(p) for p in positions})
    # and every byte of one record, each alone
    for offset in range(RECORD):
        variants.append({"edits": [{"file": "journal.bin", "xor": [[HEADER + 2 * RECORD + offset, 0x40]]}],
                         "repair": True})
        bad_sets.append({2})
    for variant, bad, f in zip(variants, bad_sets, probe(rec, variants, tmp_path)):
        good, issues, end = expected_bad_records(bad)
        assert_samples(f, base, good)
        assert brief(f["issues"]) == brief(issues), (variant, f["issues"])
        journal_issues = [i for i in f["check"] if i["kind"] in ("corrupt record", "torn tail")]
        assert brief(journal_issues) == brief(issues)
        # corrupt records stay (and stay reported); a bad tail goes, with its images
        assert brief(f["removed"], ("kind", "sample", "file")) == brief(
            [i for i in issues if i["kind"] == "torn tail"] + orphans(range(end, N)), ("kind", "sample", "file"))
        assert brief(f["after"]["issues"]) == brief([i for i in issues if i["kind"] == "corrupt record"])
        assert_samples(f["after"], base, good)
        assert f["journal_bytes"] == HEADER + end * RECORD
        for i in f["issues"]:
            if i["kind"] == "corrupt record":
                assert i["message"].startswith(f"sample {i['sample']} (bytes {i['offset']} to ")
                assert i["message"].endswith("fails its checksum: it is skipped")


def test_flipped_bytes_in_the_header(rec, tmp_path):
    variants = [{"edits": [{"file": "journal.bin", "xor": [[offset, mask]]}]}
                for offset in range(HEADER) for mask in (0x01, 0x80)]
    for variant, f in zip(variants, probe(rec, variants, tmp_path)):
        offset = variant["edits"][0]["xor"][0][0]
        assert f.get("error") == "FormatError", (offset, f)
        assert ("not an mlr journal" if offset < 8 else "corrupted header") in f["message"], (offset, f["message"])


def test_recording_json_cut_at_every_byte(rec, base, tmp_path):
    size = (rec / "recording.json").stat().st_size
    variants = [{"edits": [{"file": "recording.json", "truncate": cut}], "memory": True} for cut in range(size)]
    for cut, f in zip(range(size), probe(rec, variants, tmp_path)):
        if cut == size - 1:  # only the final newline gone
            assert_samples(f, base, list(range(N)))
            continue
        assert f.get("error") == "FormatError" and "recording.json: bad metadata" in f["message"], (cut, f)
        assert f["memory"]["rows"] == 0 and len(f["memory"]["skipped"]) == 1


def test_flipped_bytes_in_recording_json(rec, base, tmp_path):
    size = (rec / "recording.json").stat().st_size
    rng = np.random.default_rng(3)
    variants = [{"edits": [{"file": "recording.json", "xor": [[offset, mask]]}]}
                for offset in range(size) for mask in (0x01, int(rng.integers(2, 256)))]
    opened = 0
    for variant, f in zip(variants, probe(rec, variants, tmp_path)):
        if "error" in f:
            assert f["error"] == "FormatError", (variant, f)
            continue
        # a flip that leaves valid metadata of the same schema (in the label, the
        # source, the time of creation) changes no sample
        opened += 1
        assert_samples(f, base, list(range(N)))
        assert f["issues"] == [] and f["check"] == []
    assert 0 < opened < len(variants) // 2


# ---- images ----


def test_missing_image(rec, base, tmp_path):
    (rec / image_file(2)).unlink()
    f = probe_one(rec, tmp_path, repair=True)
    assert f["issues"] == []  # opening reads the journal only
    assert brief(f["check"], ("kind", "sample", "file")) == [("missing image", 2, image_file(2))]
    assert f["check"][0]["message"] == "sample 2's camera image is missing"
    assert f["images"]["camera"][2] == {"error": "FormatError",
                                         "message": f"{rec / image_file(2)}: missing: sample 2 recorded it"}
    assert [im for i, im in enumerate(f["images"]["camera"]) if i != 2] == [
        im for i, im in enumerate(base["images"]["camera"]) if i != 2]
    assert f["numeric"] == base["numeric"]
    # repair cannot bring it back and does not pretend to
    assert f["removed"] == [] and brief(f["after"]["check"]) == brief(f["check"])


@pytest.mark.parametrize("replacement", ["smaller", "gray", "same shape", "garbage", "empty", "png cut short"])
def test_replaced_image(rec, base, tmp_path, replacement):
    target = rec / image_file(1)
    if replacement == "smaller":
        mlr.write_image(target, np.zeros((H - 1, W, 3), np.uint8))
    elif replacement == "gray":
        mlr.write_image(target, np.zeros((H, W), np.uint8))
    elif replacement == "same shape":
        mlr.write_image(target, np.zeros((H, W, 3), np.uint8))
    elif replacement == "garbage":
        target.write_bytes(np.random.default_rng(1).bytes(300))
    elif replacement == "empty":
        target.write_bytes(b"")
    else:
        target.write_bytes(target.read_bytes()[:-20])
    f = probe_one(rec, tmp_path, repair=True)
    assert f["issues"] == []
    assert brief(f["check"], ("kind", "sample", "file")) == [("damaged image", 1, image_file(1))]
    error = f["images"]["camera"][1]
    assert error["error"] == "FormatError" and "differs from what was recorded" in error["message"], error
    assert str(target) in error["message"]
    assert [im for i, im in enumerate(f["images"]["camera"]) if i != 1] == [
        im for i, im in enumerate(base["images"]["camera"]) if i != 1]
    assert f["removed"] == []


def crc32c(data, crc=0):
    """CRC-32C (Castagnoli), as the journal's records use it."""
    crc ^= 0xFFFFFFFF
    for byte in data:
        crc = _CRC_TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def _crc_table():
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


_CRC_TABLE = _crc_table()


def forge(journal, position, png):
    """Rewrites record `position` to name `png` (its size and checksum), with a valid
    record checksum: what a reader must still refuse if the image is not the schema's."""
    data = bytearray(journal.read_bytes())
    at = HEADER + position * RECORD
    data[at + 24:at + 32] = len(png).to_bytes(8, "little")
    data[at + 32:at + 36] = crc32c(png).to_bytes(4, "little")
    data[at + RECORD - 4:at + RECORD] = crc32c(data[at:at + RECORD - 4]).to_bytes(4, "little")
    journal.write_bytes(bytes(data))


def test_the_python_crc_is_the_journals(rec):
    data = (rec / "journal.bin").read_bytes()
    for p in range(N):
        record = data[HEADER + p * RECORD:HEADER + (p + 1) * RECORD]
        assert crc32c(record[:-4]) == int.from_bytes(record[-4:], "little")
    assert crc32c(data[:60]) == int.from_bytes(data[60:64], "little")


@pytest.mark.parametrize("image, message", [
    (np.zeros((H - 1, W, 3), np.uint8), f"is {H - 1} x {W} by its header, the schema says {H} x {W} x 3"),
    (np.zeros((H, W), np.uint8), f"is {H} x {W} x 1, the schema says {H} x {W} x 3"),
    (None, "not a decodable image"),
])
def test_a_consistent_record_of_an_image_of_another_shape(rec, tmp_path, image, message):
    target = rec / image_file(3)
    if image is None:
        target.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(200)))
    else:
        mlr.write_image(target, image)
    forge(rec / "journal.bin", 3, target.read_bytes())
    f = probe_one(rec, tmp_path)
    assert f["indices"] == list(range(N)) and f["issues"] == []
    error = f["images"]["camera"][3]
    assert error["error"] == "FormatError" and message in error["message"], error
    assert brief(f["check"], ("kind", "sample", "file")) == [("damaged image", 3, image_file(3))]


# ---- foreign files, folders in the way, odd journals ----


def test_foreign_files(rec, base, tmp_path):
    (rec / "notes.txt").write_text("field notes")
    (rec / "extra").mkdir()
    (rec / "extra" / "data.bin").write_bytes(b"\x00" * 10)
    (rec / "left.tmp").write_text("x")
    (rec / "images" / "camera" / "readme.txt").write_text("x")
    (rec / "images" / "camera" / "000099.png").write_bytes((rec / image_file(0)).read_bytes())
    (rec / "images" / "other").mkdir()
    (rec / "images" / "other" / "000000.png").write_bytes(b"x")
    (rec / "images" / "camera" / "empty").mkdir()
    f = probe_one(rec, tmp_path, repair=True)
    assert_samples(f, base, list(range(N)))
    assert f["issues"] == []
    stray = ["left.tmp", "images/camera/readme.txt", "images/camera/000099.png", "images/other/000000.png"]
    assert sorted(i["file"] for i in f["check"]) == sorted(stray)
    assert all(i["kind"] == "orphan file" for i in f["check"])
    assert sorted(i["file"] for i in f["removed"]) == sorted(stray)
    assert f["after"]["check"] == []
    assert_samples(f["after"], base, list(range(N)))
    # what is not the recorder's business stays
    assert (rec / "notes.txt").read_text() == "field notes" and (rec / "extra" / "data.bin").exists()


def test_a_missing_journal(rec, tmp_path):
    (rec / "journal.bin").unlink()
    f = probe_one(rec, tmp_path, memory=True)
    assert f["error"] == "FileNotFoundError" and "journal.bin" in f["message"]
    assert f["memory"]["rows"] == 0 and len(f["memory"]["skipped"]) == 1


@pytest.mark.parametrize("extra", ["3 bytes", "a record of garbage", "zeros", "the last record again"])
def test_a_journal_longer_than_its_records(rec, base, tmp_path, extra):
    data = (rec / "journal.bin").read_bytes()
    tail = {"3 bytes": b"abc", "a record of garbage": np.random.default_rng(2).bytes(RECORD),
            "zeros": bytes(2 * RECORD + 5), "the last record again": data[-RECORD:]}[extra]
    f = probe_one(rec, tmp_path, edits=[{"file": "journal.bin", "append": tail.hex()}], repair=True)
    assert_samples(f, base, list(range(N)))
    assert brief(f["issues"]) == brief([torn(N, len(data), len(tail))])
    assert brief(f["removed"]) == brief(f["check"]) == brief(f["issues"])
    assert f["journal_bytes"] == len(data) and f["after"]["check"] == []


def test_a_valid_record_without_its_image(rec, base, tmp_path):
    # the journal names a sample 5 whose image never arrived: readable, and reported
    data = bytearray((rec / "journal.bin").read_bytes())
    record = bytearray(data[-RECORD:])
    record[8:16] = (N).to_bytes(8, "little")
    record[-4:] = crc32c(record[:-4]).to_bytes(4, "little")
    (rec / "journal.bin").write_bytes(bytes(data + record))
    f = probe_one(rec, tmp_path, repair=True)
    assert f["indices"] == list(range(N + 1)) and f["issues"] == []
    assert brief(f["check"], ("kind", "sample", "file")) == [("missing image", N, image_file(N))]
    assert f["images"]["camera"][N]["error"] == "FormatError"
    assert f["removed"] == []


def test_a_journal_of_another_recording(rec, tmp_path):
    other = schema()
    with mlr.Recording.create(tmp_path / "root", mlr.Schema(other.channels[:2]), label="other") as r:
        r.append(camera=sample(0)["camera"], ir=sample(0)["ir"])
    shutil.copy(tmp_path / "root" / "other" / "journal.bin", rec / "journal.bin")
    f = probe_one(rec, tmp_path)
    assert f["error"] == "FormatError" and "does not belong to this recording.json" in f["message"]


@pytest.mark.parametrize("where", ["journal.bin", "recording.json"])
def test_a_folder_where_a_file_should_be(rec, tmp_path, where):
    (rec / where).unlink()
    (rec / where).mkdir()
    f = probe_one(rec, tmp_path, memory=True)
    assert f["error"] == "FormatError" and f"{rec / where}: not a regular file" in f["message"], f
    assert f["memory"]["rows"] == 0 and len(f["memory"]["skipped"]) == 1


def test_a_folder_where_an_image_should_be(rec, base, tmp_path):
    (rec / image_file(4)).unlink()
    (rec / image_file(4)).mkdir()
    f = probe_one(rec, tmp_path, repair=True)
    assert f["issues"] == []
    error = f["images"]["camera"][4]
    assert error["error"] == "FormatError" and "not a regular file" in error["message"], error
    assert brief(f["check"], ("kind", "sample", "file")) == [("damaged image", 4, image_file(4))]
    assert f["removed"] == [] and (rec / image_file(4)).is_dir()


@pytest.mark.parametrize("where", ["images", "images/camera"])
def test_a_file_where_the_image_folder_should_be(rec, base, tmp_path, where):
    shutil.rmtree(rec / where)
    (rec / where).write_text("not a folder")
    f = probe_one(rec, tmp_path, repair=True)
    assert_samples({**f, "images": base["images"]}, base, list(range(N)))
    assert all(im["error"] == "FormatError" and "missing" in im["message"] for im in f["images"]["camera"])
    missing = [{"kind": "missing image", "sample": i, "file": image_file(i)} for i in range(N)]
    # a stray file inside images/ is an orphan like any other
    stray = [{"kind": "orphan file", "sample": None, "file": where}] if where == "images/camera" else []
    keys = ("kind", "sample", "file")
    assert brief(f["check"], keys) == brief(missing + stray, keys)
    assert brief(f["removed"], keys) == brief(stray, keys)
    assert brief(f["after"]["check"], keys) == brief(missing, keys)
    assert (rec / where).exists() == (not stray)


def test_a_memory_of_damaged_recordings_opens(rec, tmp_path):
    # every kind of damage beside each other: Memory opens, skips or reports, never fails
    root = rec.parent
    for name in ("cut", "flipped", "nojson", "dirjournal", "noimage"):
        shutil.copytree(rec, root / name)
    journal = (rec / "journal.bin").read_bytes()
    (root / "cut" / "journal.bin").write_bytes(journal[:HEADER + 2 * RECORD + 9])
    flipped = bytearray(journal)
    flipped[HEADER + RECORD + 40] ^= 0xFF
    (root / "flipped" / "journal.bin").write_bytes(bytes(flipped))
    (root / "nojson" / "recording.json").unlink()
    (root / "dirjournal" / "journal.bin").unlink()
    (root / "dirjournal" / "journal.bin").mkdir()
    (root / "noimage" / image_file(0)).unlink()
    code = textwrap.dedent(f"""
        import faulthandler, json
        faulthandler.enable()
        import mlr
        for skip in (False, True):
            m = mlr.Memory.open({str(root)!r}, skip_damaged=skip)
            print(json.dumps({{"rows": len(m), "recordings": [r.path.name for r in m.recordings],
                              "skipped": len(m.skipped), "issues": sorted(i.kind for i in m.issues)}}))
        """)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    plain, skipping = (json.loads(line) for line in result.stdout.splitlines())
    assert plain["recordings"] == skipping["recordings"] == ["cut", "flipped", "noimage", "r"]
    assert plain["skipped"] == skipping["skipped"] == 2
    assert plain["rows"] == 2 + 4 + 5 + 5
    assert plain["issues"] == ["corrupt record", "torn tail"]
    assert skipping["rows"] == 2 + 4 + 4 + 5
    assert skipping["issues"] == ["corrupt record", "missing image", "orphan file", "orphan file", "orphan file",
                                  "torn tail"]
