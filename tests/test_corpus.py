"""``fitting.fit_corpus``: a corpus fitted on a real LocalCluster of two worker processes,
written to Parquet, resumed, and run through a worker killed and a client interrupted."""

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pandas as pd
import pytest
from reader_samples import write_getcontours

import data_synthetic
import fitting
from fitting import _corpus
from fitting.readers import write_contours_csv
from jtongue.model import FIELDS

#: Frames per file: two of our CSVs (frame column), two GetContours long exports.  With
#: chunks of 64, every chunk is solved in queues of 32 (one compiled program for all).
SIZES = {"a.csv": 64, "b.txt": 64, "c.csv": 48, "d.txt": 40}
CHUNK = 64
NUMERIC = ["rms_mm", "max_mm", "noise_mm", *FIELDS]


@pytest.fixture(scope="module")
def frames():
    # 24 shapes through the vowels, each frame one of them with its own 0.3 mm noise (model
    # contours cost more to make than these fits)
    shapes = data_synthetic.vowel_sequence(24, noise_mm=0.0, seed=11)[0]
    rng = np.random.default_rng(11)
    out, k = {}, 0
    for name, n in SIZES.items():
        out[name] = {}
        for i in range(n):
            c = shapes[(k + i) % len(shapes)]
            out[name][str(i)] = c + rng.normal(0.0, 0.3, c.shape)
        k += n
    return out


@pytest.fixture(scope="module")
def corpus(tmp_path_factory, frames):
    folder = tmp_path_factory.mktemp("corpus")
    for name, contours in frames.items():
        if name.endswith(".csv"):
            write_contours_csv(contours, folder / name)
        else:
            write_getcontours(folder / name, contours)
    return folder


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    cluster = _corpus.local_cluster(2)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture(scope="module")
def first(corpus, client, tmp_path_factory):
    out = tmp_path_factory.mktemp("first") / "results.parquet"
    summary = fitting.fit_corpus(corpus, out, client=client, chunk=CHUNK)
    return out, summary, _corpus.read_corpus(out)


def _key(df):
    return list(zip(df["source"].map(os.path.basename), df["frame"], strict=True))


def _complete(df):
    """Every frame of the corpus exactly once."""
    keys = _key(df)
    assert len(keys) == len(set(keys)) == sum(SIZES.values())
    assert set(keys) == {(name, str(i)) for name, n in SIZES.items() for i in range(n)}


def _parts(out):
    return sorted(p.name for p in out.glob("part-*.parquet"))


def _watch(out, action, min_parts=1):
    """Run ``action()`` from a thread once ``min_parts`` partitions are in ``out``; the
    number of partitions there at that moment is put in the returned list."""
    seen: list[int] = []

    def loop():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            n = len(_parts(out)) if out.exists() else 0
            if n >= min_parts:
                seen.append(n)
                action()
                return
            time.sleep(0.005)

    t = threading.Thread(target=loop, daemon=True)
    t.start()
    return t, seen


def test_corpus_rows_equal_fitting_each_frame_alone(first, frames):
    out, summary, df = first
    _complete(df)
    assert (summary.frames, summary.fitted, summary.skipped, summary.failures) == (
        216, 216, 0, [])
    assert summary.sources == 4 and summary.workers == 2
    assert len(_parts(out)) == 4  # a: 64, b: 64, c: 48, d: 40 frames
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files
    assert pd.read_parquet(out / "_failures.parquet").empty
    # the dataset as a whole reads with pandas (the bookkeeping files are not part of it)
    assert len(pd.read_parquet(out)) == 216
    # the times the inputs give: GetContours' TIME (frame / 60 s, 4 decimals), none in our
    # CSVs written without them
    gc = df["source"].str.endswith(".txt")
    np.testing.assert_allclose(df.loc[gc, "time"], (df.loc[gc, "frame"].astype(int) / 60).round(4),
                               rtol=0, atol=1e-12)
    assert df.loc[~gc, "time"].isna().all() and gc.sum() == 64 + 40
    free = fitting.DEFAULT_FREE
    assert {f"std_{k}" for k in free} <= set(df.columns)
    for (name, key), row in zip(_key(df), df.itertuples(index=False), strict=True):
        r = fitting.fit_contour(frames[name][key])
        assert (row.converged, row.message, row.steps, row.starts, row.tip_visible) == (
            r.converged, r.message, r.steps, r.starts, r.tip_visible)
        got = np.array([getattr(row, k) for k in NUMERIC])
        want = np.array([r.rms_mm, r.max_mm, r.noise_mm,
                         *np.asarray(r.params.as_vector(), dtype=float)])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose([getattr(row, f"std_{k}") for k in free],
                                   [r.std[k] for k in free], rtol=1e-9, atol=1e-12)


def test_a_worker_killed_mid_run_changes_nothing(corpus, client, first, tmp_path):
    out = tmp_path / "killed.parquet"
    pids = client.run(os.getpid)
    killed: list[str] = []

    def kill():
        # a worker that is fitting a chunk, so that its task is retried elsewhere
        busy = [w for w, keys in client.processing().items() if keys and w in pids]
        victim = (busy or list(pids))[0]
        killed.append(victim)
        os.kill(pids[victim], signal.SIGKILL)

    t, seen = _watch(out, kill)
    summary = fitting.fit_corpus(corpus, out, client=client, chunk=CHUNK)
    t.join()
    assert killed and seen[0] < 4  # killed while partitions were still to come
    assert summary.fitted == 216 and summary.failures == []
    df = _corpus.read_corpus(out)
    _complete(df)
    # identical to the run without a fault (the same chunks, the same programs)
    pd.testing.assert_frame_equal(df.drop(columns="source"),
                                  first[2].drop(columns="source"), check_exact=True)
    client.wait_for_workers(2, timeout=60)


def test_an_interrupted_run_resumes_with_only_the_remaining_frames(corpus, client, first,
                                                                   tmp_path):
    """Ctrl-C of a real ``jtongue corpus fit`` process (SIGINT once its first partition is
    written; it runs on the fixture's cluster), then a rerun in this process."""
    # three copies of the corpus in chunks of 16: 42 chunks, seconds of work still to come
    # when the first partition is written, however busy the machine is
    folder = tmp_path / "inputs"
    folder.mkdir()
    copies = 3
    for k in range(copies):
        for f in sorted(corpus.iterdir()):
            (folder / f"{k}{f.name}").write_bytes(f.read_bytes())
    total = copies * sum(SIZES.values())
    out = tmp_path / "resumed.parquet"
    small = 16
    # the command as a shell runs it: a pytest-xdist worker ignores SIGINT, and a child
    # would inherit that (Python then installs no KeyboardInterrupt handler)
    cmd = [sys.executable, "-c", "import signal, sys; "
           "signal.signal(signal.SIGINT, signal.default_int_handler); "
           "from jtongue.cli import main; sys.exit(main(sys.argv[1:]))",
           "corpus", "fit", str(folder), "--out", str(out),
           "--scheduler", client.scheduler.address, "--chunk", str(small), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None \
            and not (out.exists() and _parts(out)):
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err  # interrupted, not finished
    written = len(_corpus.read_corpus(out))
    assert 0 < written < total
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no half-written file
    summary = fitting.fit_corpus(folder, out, client=client)  # the chunk size is the dataset's
    assert (summary.skipped, summary.fitted) == (written, total - written)
    df = _corpus.read_corpus(out)
    keys = list(zip(df["source"].map(os.path.basename), df["frame"], strict=True))
    assert len(keys) == len(set(keys)) == total  # every frame once
    # each copy's frames, fitted in other chunks, equal the first run's to rounding
    want = first[2].assign(name=first[2]["source"].map(os.path.basename))
    want = want.set_index(["name", "frame"])[NUMERIC]
    for k in range(copies):
        mine = df[df["source"].map(os.path.basename).str.startswith(str(k))]
        mine = mine.assign(name=mine["source"].map(lambda s: os.path.basename(s)[1:]))
        got = mine.set_index(["name", "frame"])[NUMERIC].loc[want.index]
        np.testing.assert_allclose(got.to_numpy(float), want.to_numpy(float),
                                   rtol=1e-12, atol=1e-12)
    again = fitting.fit_corpus(folder, out, client=client)  # nothing left to do
    assert (again.skipped, again.fitted) == (total, 0)
    with pytest.raises(ValueError, match="other options .*max_steps"):
        fitting.fit_corpus(folder, out, client=client, max_steps=100)
    with pytest.raises(ValueError, match=f"chunks of {small} frames, not 32"):
        fitting.fit_corpus(folder, out, client=client, chunk=32)


def test_a_corrupt_file_is_listed_and_a_bad_frame_is_a_row(corpus, client, frames, tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    (folder / "c.csv").write_bytes((corpus / "c.csv").read_bytes())
    (folder / "broken.csv").write_text("x_mm,y_mm,frame\n1.0,2.0,0\nnot,a,number\n")
    short = dict(frames["d.txt"])
    short["5"] = short["5"][:6]  # too few points to fit
    write_getcontours(folder / "short.txt", short)
    out = tmp_path / "out.parquet"
    summary = fitting.fit_corpus(sorted(folder.glob("*")), out, client=client, chunk=CHUNK)
    assert [f[0] for f in summary.failures] == [str(folder / "broken.csv")]
    assert "line 3" in summary.failures[0][2] and "failed: " in summary.text()
    failures = pd.read_parquet(out / "_failures.parquet")
    assert failures["source"].tolist() == [str(folder / "broken.csv")]
    df = _corpus.read_corpus(out)
    assert summary.fitted == len(df) == 48 + 40
    bad = df[(df["source"] == str(folder / "short.txt")) & (df["frame"] == "5")].iloc[0]
    assert not bad["converged"] and bad["message"].startswith("not fitted: ")
    assert "points" in bad["message"] and np.isnan(bad["rms_mm"])
    assert summary.not_converged >= 1
    good = df[df["converged"]]
    assert len(good) >= len(df) - 1
    assert np.isfinite(good[["rms_mm", *FIELDS]].to_numpy()).all()


def test_inputs_are_checked(corpus, tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        fitting.fit_corpus([tmp_path / "nothing.csv"], tmp_path / "o")
    with pytest.raises(ValueError, match="matches no file"):
        fitting.fit_corpus([str(tmp_path / "*.csv")], tmp_path / "o")
    with pytest.raises(ValueError, match="chunk must be a positive integer"):
        fitting.fit_corpus(corpus, tmp_path / "o", chunk=0)
    assert _corpus._expand([str(corpus / "*.txt"), corpus / "a.csv", corpus]) == [
        corpus / "b.txt", corpus / "d.txt", corpus / "a.csv", corpus / "c.csv"]


def test_the_command_runs_on_a_scheduler_and_reports_failures(corpus, client, tmp_path, capsys):
    from jtongue.cli import main

    (tmp_path / "broken.csv").write_text("x_mm,y_mm\n")
    out = tmp_path / "cmd.parquet"
    argv = ["corpus", "fit", str(corpus / "c.csv"), str(tmp_path / "broken.csv"), "--out",
            str(out), "--scheduler", client.scheduler.address, "--chunk", "64"]
    assert main(argv) == 1  # an input could not be read
    text, err = capsys.readouterr()
    assert text.startswith("48 frames fitted") and f"failed: {tmp_path / 'broken.csv'}" in text
    assert "48/48" in err  # the progress bar: of the frames of the readable inputs
    argv.append("--quiet")
    assert len(_corpus.read_corpus(out)) == 48
    assert main(argv[:3] + argv[4:]) == 0  # the good input alone: nothing left to fit
    assert capsys.readouterr().out.startswith("0 frames fitted")
    with pytest.raises(SystemExit):
        main([*argv[:3], "--out", str(out), "--workers", "2", "--scheduler", "x"])
    assert "not allowed with" in capsys.readouterr().err


@pytest.fixture(scope="module")
def copies(corpus, client, tmp_path_factory):
    """Four copies of c.csv (48 frames each) fitted in chunks of 16: 12 chunks for a client
    that may have at most 3 per worker thread (6) in flight."""
    folder = tmp_path_factory.mktemp("copies")
    for k in range(4):
        (folder / f"{k}c.csv").write_bytes((corpus / "c.csv").read_bytes())
    out = tmp_path_factory.mktemp("copies_out") / "results.parquet"
    summary = fitting.fit_corpus(folder, out, client=client, chunk=16)
    return folder, out, summary


def test_the_client_holds_a_bounded_number_of_chunks_and_frames(copies):
    _, out, summary = copies
    assert summary.fitted == 4 * 48 and summary.failures == []
    limit = _corpus.IN_FLIGHT * summary.workers
    # the bound was reached (the client kept the workers fed) and never passed, though all
    # 12 chunks could have been sent at once
    assert summary.peak_in_flight == limit == 6
    # one input being cut into chunks and the chunks in flight: at most 48 + 6 * 16 frames,
    # fewer than the 192 of the corpus
    assert 48 < summary.peak_frames_held <= 48 + limit * 16 < 4 * 48
    assert len(_parts(out)) == 12


def test_the_embedded_cluster_keeps_short_logs(client):
    # Dask's logs hold every task's arguments (the chunk's contours) for their last events:
    # 1000 by default, a memory that grew with the corpus; the embedded cluster keeps 50
    def log_lengths(dask_worker):
        return dask_worker.state.stimulus_log.maxlen, dask_worker.state.log.maxlen

    assert set(client.run(log_lengths).values()) == {(_corpus.LOG_LENGTH,) * 2}
    assert client.cluster.scheduler.transition_log.maxlen == _corpus.LOG_LENGTH


def test_a_changed_input_replaces_its_old_partitions(copies, client, frames, monkeypatch,
                                                     caplog):
    folder, out, _ = copies
    before = _parts(out)
    path = folder / "0c.csv"
    # the same path, other contents: 40 frames, now with times
    new = {str(i): frames["d.txt"][str(i)] for i in range(40)}
    write_contours_csv(new, path, times={k: int(k) / 100 for k in new})
    old_id = _corpus._path_id(path)
    mine = [p for p in before if p.startswith(f"part-{old_id}-")]
    assert len(mine) == 3

    written = []
    real = _corpus._write_parquet

    def check(table, where):
        # every partition written: no partition of the old version is still there
        assert not [p for p in mine if (out / p).exists()]
        written.append(where.name)
        real(table, where)

    monkeypatch.setattr(_corpus, "_write_parquet", check)
    with caplog.at_level("WARNING", logger="fitting.corpus"):
        summary = fitting.fit_corpus(folder, out, client=client)
    assert f"{path} changed since it was fitted" in caplog.text
    assert (summary.fitted, summary.skipped, summary.superseded) == (40, 3 * 48, 48)
    assert summary.changed == [str(path)] and "48 frames of their old versions" in summary.text()
    assert sorted(set(_parts(out)) - set(before)) == sorted(w for w in written
                                                            if w.startswith("part-"))
    df = _corpus.read_corpus(out)
    keys = list(zip(df["source"], df["frame"], strict=True))
    assert len(keys) == len(set(keys)) == 3 * 48 + 40  # one version of every frame
    changed = df[df["source"] == str(path)]
    assert changed["frame"].tolist() == [str(i) for i in range(40)]
    np.testing.assert_array_equal(changed["time"], np.arange(40) / 100)
    assert df.loc[df["source"] != str(path), "time"].isna().all()
    # an input that is not among a run's inputs keeps its partitions
    again = fitting.fit_corpus(folder / "1c.csv", out, client=client)
    assert (again.fitted, again.superseded) == (0, 0) and len(_corpus.read_corpus(out)) == len(df)


def test_a_dataset_of_the_first_layout_and_other_reading_options_are_refused(corpus, tmp_path):
    import json

    out = tmp_path / "old.parquet"
    out.mkdir()
    (out / "_corpus.json").write_text(json.dumps({"format": "jtongue.corpus", "version": 1,
                                                  "chunk": 256, "options": {}}))
    with pytest.raises(ValueError, match="format version 1, not 2.*another --out"):
        fitting.fit_corpus(corpus, out)
    with pytest.raises(ValueError, match="fps must be a positive"):
        fitting.fit_corpus(corpus, tmp_path / "o", fps=0)
    with pytest.raises(ValueError, match="mm_per_px must be a positive"):
        fitting.fit_corpus(corpus, tmp_path / "o", mm_per_px=-1)
    assert not (tmp_path / "o").exists()
    # reading options differ from the defaults: kept in the manifest (they change the rows)
    assert _corpus._read_options("auto", None, None, None, None) == {}
    assert _corpus._read_options("deeplabcut", "px", 0.2, (300, 200), 60) == {
        "format": "deeplabcut", "units": "px", "mm_per_px": 0.2, "origin_px": [300.0, 200.0],
        "fps": 60.0}


def test_reading_options_reach_the_reader_and_the_command_passes_them(tmp_path, monkeypatch,
                                                                      capsys):
    from reader_samples import frames as sample_frames, write_dlc_csv

    from jtongue.cli import main

    truth = sample_frames(3)
    dlc = write_dlc_csv(tmp_path / "dlc.csv", truth, mm_per_px=0.2, origin_px=(300.0, 200.0))
    read = _corpus._read_options("auto", None, 0.2, (300, 200), 50)
    got = list(_corpus._read_source(dlc, read))
    assert [(k, t) for k, t, _ in got] == [("0", 0.0), ("1", 0.02), ("2", 0.04)]
    for (_, _, p), want in zip(got, truth.values(), strict=True):
        np.testing.assert_allclose(p, want, atol=1e-12)
    seen = {}

    def fake(inputs, out, **kw):
        seen.update(kw)
        return _corpus.CorpusSummary(out=out)

    monkeypatch.setattr(_corpus, "fit_corpus", fake)
    assert main(["corpus", "fit", str(dlc), "--out", str(tmp_path / "o"), "--mm-per-px", "0.2",
                 "--origin-px", "300,200", "--fps", "50", "--quiet"]) == 0
    capsys.readouterr()
    assert (seen["mm_per_px"], seen["origin_px"], seen["fps"], seen["format"]) == (
        0.2, (300.0, 200.0), 50.0, "auto")
