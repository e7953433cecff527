"""Malformed recording files: a clear ParameterError naming the file, exit 2 (issue 7)."""

import io
import json

import numpy as np
import pytest

from rig import Load, Recording, preset
from rig.cli import main
from rig.errors import ParameterError
from rig.workflows.experiments import twitch_condition
from rig.engines import simulate_one


@pytest.fixture(scope="module")
def rec():
    return simulate_one(twitch_condition(preset("plantaris"), Load.from_paper_units(ke=66),
                                         duration_s=0.01))


def _npz(path, **arrays):
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    return path


def _rewrite_npz(src, dst, change):
    with np.load(src) as z:
        d = {k: z[k] for k in z.files}
    change(d)
    return _npz(dst, **d)


def _rewrite_csv(src, dst, change):
    lines = src.read_text().splitlines()
    dst.write_text("\n".join(change(lines)) + "\n")
    return dst


def _meta_change(fn):
    def change(d):
        meta = json.loads(str(d["meta"]))
        fn(meta)
        d["meta"] = np.array(json.dumps(meta))
    return change


def malformed(tmp, rec):
    good_npz = rec.save(tmp / "good.npz")
    good_csv = rec.save(tmp / "good.csv")
    (tmp / "folder.npz").mkdir()
    (tmp / "empty.npz").write_bytes(b"")
    (tmp / "empty.csv").write_text("")
    (tmp / "garbage.npz").write_bytes(bytes(range(256)) * 4)
    (tmp / "garbage.csv").write_bytes(bytes(range(256)) * 4)
    (tmp / "truncated.npz").write_bytes(good_npz.read_bytes()[:300])
    nan = tmp / "nan.npz"
    _rewrite_npz(good_npz, nan, lambda d: d["g_N"].__setitem__(3, np.nan))
    return {
        "missing file": (tmp / "nope.npz", "does not exist"),
        "a folder named x.npz": (tmp / "folder.npz", "is not a file"),
        "empty npz": (tmp / "empty.npz", "is not a readable NPZ file"),
        "empty csv": (tmp / "empty.csv", "is not a rig CSV"),
        "binary garbage npz": (tmp / "garbage.npz", "is not a readable NPZ file"),
        "binary garbage csv": (tmp / "garbage.csv", "is not UTF-8 at line 2 (byte 0x80"),
        "truncated npz": (tmp / "truncated.npz", "is not a readable NPZ file"),
        "npz without meta": (_rewrite_npz(good_npz, tmp / "nometa.npz",
                                          lambda d: d.pop("meta")), "no 'meta' entry"),
        "npz missing column": (_rewrite_npz(good_npz, tmp / "nocol.npz",
                                            lambda d: d.pop("x1_m")), "lacks the column(s) x1_m"),
        "arrays of different lengths": (_rewrite_npz(
            good_npz, tmp / "ragged.npz", lambda d: d.__setitem__("f_N", d["f_N"][:-2])),
            "column f_N has"),
        "NaN sample": (nan, "NaN or infinite sample"),
        "bad meta JSON": (_rewrite_npz(good_npz, tmp / "badmeta.npz",
                                       lambda d: d.__setitem__("meta", np.array("{nope"))),
                          "meta is not valid JSON"),
        "meta lacks a key": (_rewrite_npz(good_npz, tmp / "nodt.npz",
                                          _meta_change(lambda m: m.pop("dt_s"))),
                             "meta lacks dt_s"),
        "bad parameter in meta": (_rewrite_npz(
            good_npz, tmp / "badki.npz", _meta_change(lambda m: m["muscle_si"].update(ki=-1))),
            "bad parameter"),
        "newer format": (_rewrite_npz(good_npz, tmp / "v99.npz",
                                      _meta_change(lambda m: m.update(format_version=99))),
                         "format_version 99"),
        "non-uniform time": (_rewrite_npz(
            good_npz, tmp / "jitter.npz", lambda d: d["time_s"].__setitem__(5, d["time_s"][5]
                                                                             + 1e-6)),
            "time_s is not uniform at row 5"),
        "csv header only": (_rewrite_csv(good_csv, tmp / "header.csv", lambda ls: ls[:2]),
                            "has a header but no samples"),
        "csv wrong columns": (_rewrite_csv(good_csv, tmp / "cols.csv",
                                           lambda ls: [ls[0], "a,b,c"] + ls[2:]), "has the header"),
        "ragged csv": (_rewrite_csv(good_csv, tmp / "raggedrow.csv",
                                    lambda ls: ls[:5] + [ls[5] + ",1"] + ls[6:]),
                       "row 6 has 8 fields"),
        "csv text value": (_rewrite_csv(good_csv, tmp / "text.csv",
                                        lambda ls: ls[:4] + ["x" + ls[4]] + ls[5:]),
                           "not a number"),
        "unknown suffix": (tmp / "good.txt", "unknown format"),
        "latin-1 csv": (_latin1(good_csv, tmp / "latin1.csv"),
                        "is not UTF-8 at line 1 (byte 0xb5, 'µ' in Latin-1"),
    }


def _latin1(src, dst):
    """The rig CSV with a 'µ' written in Latin-1 into its meta line (saved by an editor)."""
    lines = src.read_text().splitlines()
    lines[0] = lines[0].replace('"name": "', '"name": "µ', 1)
    dst.write_bytes(("\n".join(lines) + "\n").encode("latin-1"))
    return dst


def test_good_files_round_trip(tmp_path, rec):
    for suffix in ("npz", "csv"):
        back = Recording.load(rec.save(tmp_path / f"r.{suffix}"))
        assert np.array_equal(back.g_N, rec.g_N) and back.meta["format_version"] == 1


def test_files_without_format_version_still_load(tmp_path, rec):
    # files written before format versions (rig 0.1) have the same layout
    p = _rewrite_npz(rec.save(tmp_path / "r.npz"), tmp_path / "old.npz",
                     _meta_change(lambda m: m.pop("format_version")))
    assert np.array_equal(Recording.load(p).g_N, rec.g_N)


def test_every_malformed_file_is_a_parameter_error(tmp_path, rec):
    (tmp_path / "good.txt").write_text("x")
    cases = malformed(tmp_path, rec)
    assert len(cases) >= 19
    for label, (path, match) in cases.items():
        with pytest.raises(ParameterError, match="recording file") as exc:
            Recording.load(path)
        assert match in str(exc.value), (label, str(exc.value))
        assert str(path) in str(exc.value), label


def test_render_exits_2_on_malformed_files(tmp_path, rec, capsys):
    (tmp_path / "good.txt").write_text("x")
    for label, (path, match) in list(malformed(tmp_path, rec).items())[::3]:
        out = tmp_path / "v.gif"
        assert main(["render", "--recording", str(path), "--out", str(out), "--quiet"]) == 2, label
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--recording" in err[0] and match in err[0], (label, err)
        assert not out.exists()
