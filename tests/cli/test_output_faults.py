"""Output faults, through the CLI in a subprocess: output paths checked before a run (exit 2,
one line), a write that fails while running (disk full: exit 1, one line naming the file and
the OS error, the summary printed, the log readable up to the fault), and the argument and
summary checks of ``quadform run``.

Full and read-only filesystems are small tmpfs mounts (root only; skipped where ``mount`` is
not permitted), or ``/dev/full``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import pytest

from tests.support.paths import DATA, ROOT, SCENARIOS

PAGE = 4096


def cli(*argv: str, cwd: Path | str = ROOT) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "quadform.cli", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


def one_error(r: subprocess.CompletedProcess, code: int, *fragments: str) -> str:
    """The run exited ``code`` with exactly one stderr line ``error: ...`` holding ``fragments``."""
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("warning: ")]
    assert r.returncode == code, r.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    assert "Traceback" not in r.stderr and "panicked" not in r.stderr and "error logging message" not in r.stderr
    return lines[0]


class Mounts:
    """tmpfs mounts made by one test, unmounted at teardown."""

    def __init__(self, base: Path) -> None:
        self.base, self.made = base, []

    def tmpfs(self, name: str, size: int, ro: bool = False) -> Path:
        d = self.base / name
        d.mkdir()
        opts = f"size={size}" + (",ro" if ro else "")
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, f"qf-{uuid.uuid4().hex[:8]}", str(d)],
                           capture_output=True, text=True)
        if r.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here ({(r.stderr or r.stdout).strip() or 'mount failed'}): "
                        "needs root and mount permission")
        self.made.append(d)
        return d

    def full(self, name: str, free_pages: int = 0, size: int = 64 * 1024) -> Path:
        """A tmpfs with ``free_pages`` pages left free (a blob fills the rest)."""
        d = self.tmpfs(name, size)
        with open(d / "blob", "wb") as f:
            try:
                f.write(b"\0" * (size - free_pages * PAGE))
            except OSError:
                pass
        st = os.statvfs(d)
        assert st.f_bfree * st.f_frsize == free_pages * PAGE
        return d

    def close(self) -> None:
        for d in reversed(self.made):
            subprocess.run(["umount", str(d)], capture_output=True)


@pytest.fixture
def mounts(tmp_path):
    if sys.platform != "linux" or not hasattr(os, "geteuid") or os.geteuid() != 0:
        pytest.skip("tmpfs mounts need root on Linux")
    m = Mounts(tmp_path)
    yield m
    m.close()


def read_back(path: Path):
    from quadform.mcaplog import load_truncated

    return load_truncated(path)


def mcap_messages(path: Path) -> tuple[int, int]:
    """(messages, last log time [ns]) that the third-party ``mcap`` reader gets before the tear."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    n = last = 0
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, record_size_limit=1 << 32).records:
                if isinstance(rec, Message):
                    n, last = n + 1, max(last, rec.log_time)
        except Exception:  # noqa: BLE001 - the torn chunk the disk had no room for
            pass
    return n, last


RUN = ("run", "paper_iv_a")


# -- a write that fails while the run is running -----------------------------------------------
def test_disk_full_during_run_stops_it_with_the_summary_and_keeps_the_chunks(mounts, tmp_path):
    disk = mounts.tmpfs("disk", 1 << 20)
    out, summary = disk / "iv_a.mcap", disk / "summary.json"
    r = cli(*RUN, "--out", out, "--summary", summary)
    line = one_error(r, 1, "error: run failed: t=", f"cannot write the log {out}: No space left on device",
                     f"log kept up to the failure in {out}; cannot write the summary {summary}: No space left on device")
    assert not summary.exists()  # no half-written JSON
    t_fail = float(line.split("t=")[1].split(" s:")[0])
    assert 0 < t_fail < 20
    assert r.stdout.startswith("scenario paper_iv_a: t_end = ") and "R1" in r.stdout and "R2" in r.stdout
    assert float(r.stdout.split("t_end = ")[1].split(" s")[0]) == t_fail  # the summary of the rows run
    log = read_back(out)
    assert log.truncated and 0 < log.result.t.size and log.result.t[-1] <= t_fail
    # what was kept is the complete run's beginning, value for value
    ref = tmp_path / "ref.mcap"
    assert cli(*RUN, "--out", ref, "--quiet").returncode == 0
    from quadform.mcaplog import read_mcap

    full = read_mcap(ref).result
    k = log.result.t.size
    assert np.array_equal(log.result.t, full.t[:k]) and np.array_equal(log.result.data, full.data[:k])
    # and a third-party reader reads the same messages up to the torn chunk
    n, last = mcap_messages(out)
    assert n > 1000 and abs(last / 1e9 - log.result.t[-1]) < 0.05
    one_error(cli("replay", out, "--summary"), 2, f"{out}: no summary in the log (the log was cut short: the run was killed "
                                               "or its disk was full)")


def test_disk_full_when_the_log_is_finished_fails_the_run(mounts, tmp_path):
    """A short run's rows reach the file only when it is closed: that write fails."""
    ref = tmp_path / "ref.mcap"
    assert cli(*RUN, "--set", "time.stop=0.2", "--out", ref, "--quiet").returncode == 0
    from mcap.reader import make_reader

    with open(ref, "rb") as f:  # the bytes written when the sink opens: up to the first chunk
        opened = make_reader(f).get_summary().chunk_indexes[0].chunk_start_offset
    size = ref.stat().st_size
    free = opened // PAGE + 1
    assert free * PAGE < size, "the chunk and summary must not fit"
    disk = mounts.full("disk", free_pages=free)
    out = disk / "short.mcap"
    r = cli(*RUN, "--set", "time.stop=0.2", "--out", out)
    one_error(r, 1, "error: run failed: t=0.2 s: ", f"cannot write the log {out}: No space left on device")
    assert "scenario paper_iv_a: t_end = 0.2 s" in r.stdout
    log = read_back(out)
    assert log.truncated and log.result.t.size == 0 and log.meta  # the run's metadata is there, no chunk


def test_summary_to_dev_full_is_printed_then_exit_1():
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    r = cli(*RUN, "--set", "time.stop=0.1", "--summary", "/dev/full")
    one_error(r, 1, "error: cannot write the summary /dev/full: No space left on device")
    assert r.stdout.startswith("scenario paper_iv_a: t_end = 0.1 s")


# -- output paths checked before the run -------------------------------------------------------
def test_dev_full_as_the_log_is_refused_before_the_run():
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this system")
    r = cli(*RUN, "--out", "/dev/full")
    one_error(r, 2, "error: --out /dev/full: not a regular file (a character device); give a file name")
    assert r.stdout == ""


def test_full_disk_is_refused_before_the_run(mounts):
    disk = mounts.full("disk")
    for opt, name in (("--out", "a.mcap"), ("--summary", "s.json")):
        r = cli(*RUN, opt, disk / name)
        one_error(r, 2, f"error: {opt} {disk / name}: No space left on device (0 bytes free on the filesystem of {disk})")
        assert not (disk / name).exists()


def test_read_only_filesystem_is_refused_before_the_run(mounts):
    ro = mounts.tmpfs("ro", 1 << 20, ro=True)
    r = cli(*RUN, "--out", ro / "a.mcap")
    one_error(r, 2, f"error: --out {ro / 'a.mcap'}: cannot write: Read-only file system")
    r = cli(*RUN, "--summary", ro / "sub" / "s.json")
    one_error(r, 2, f"error: --summary {ro / 'sub' / 's.json'}: cannot create the folder {ro / 'sub'}: Read-only file system")
    r = cli("sweep", DATA / "sweep" / "grid.yaml", "--out", ro / "sweep")
    one_error(r, 2, f"error: --out {ro / 'sweep'}: cannot create the folder: Read-only file system")
    r = cli("report", "--quick", "--out", ro)
    one_error(r, 2, f"error: --out {ro}: cannot write into the folder: Read-only file system")


@pytest.mark.parametrize("make, argv, message", [
    ("dir", ["--out", "{p}"], "error: --out {p}: is a folder, expected a file name"),
    ("dir", ["--summary", "{p}"], "error: --summary {p}: is a folder, expected a file name"),
    ("file", ["--out", "{p}/a.mcap"], "error: --out {p}/a.mcap: {p} is a file, not a folder"),
    ("file", ["--summary", "{p}/sub/s.json"], "error: --summary {p}/sub/s.json: {p} is a file, not a folder"),
])
def test_a_folder_as_a_file_or_a_file_as_a_folder_is_refused(tmp_path, make, argv, message):
    p = tmp_path / "thing"
    p.mkdir() if make == "dir" else p.write_text("x")
    r = cli(*RUN, *(a.format(p=p) for a in argv))
    one_error(r, 2, message.format(p=p))
    assert sorted(tmp_path.iterdir()) == [p]


def test_a_failed_check_or_a_bad_scenario_leaves_no_file(tmp_path):
    out, folder = tmp_path / "new" / "a.mcap", tmp_path / "adir"
    folder.mkdir()
    r = cli(*RUN, "--out", out, "--summary", folder)  # --out passes its check, --summary fails
    one_error(r, 2, "--summary")
    assert not out.parent.exists()
    bad = tmp_path / "bad.yaml"
    bad.write_text("blocks: {a: {type: nope}}\n")
    r = cli("run", bad, "--out", tmp_path / "b" / "b.mcap", "--summary", tmp_path / "b" / "s.json")
    assert r.returncode == 2 and not (tmp_path / "b").exists()


def test_replay_outputs_are_checked_before_writing(tmp_path, mounts):
    log = tmp_path / "run.mcap"
    assert cli(*RUN, "--set", "time.stop=0.1", "--out", log, "--quiet").returncode == 0
    afile = tmp_path / "afile"
    afile.write_text("x")
    one_error(cli("replay", log, "--plot", afile), 2, f"error: --plot {afile}: is a file, expected a folder")
    one_error(cli("replay", log, "--layout", tmp_path), 2, f"error: --layout {tmp_path}: is a folder, expected a file name")
    one_error(cli("replay", log, "--layout", afile / "l.json"), 2, f"{afile} is a file, not a folder")
    ro = mounts.tmpfs("ro", 1 << 20, ro=True)
    one_error(cli("replay", log, "--plot", ro / "p"), 2, f"error: --plot {ro / 'p'}: cannot create the folder: Read-only file system")
    disk = mounts.full("disk", free_pages=2)
    r = cli("replay", log, "--plot", disk / "p")  # passes the check, the disk fills up while drawing
    one_error(r, 1, f"error: cannot write the figure {disk / 'p'}/", ".png: No space left on device")
    if os.path.exists("/dev/full"):
        one_error(cli("replay", log, "--layout", "/dev/full"), 1, "error: cannot write the layout /dev/full: No space left on device")


def test_sweep_report_graph_and_fmu_outputs_are_checked(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("x")
    one_error(cli("sweep", DATA / "sweep" / "grid.yaml", "--out", afile), 2, f"error: --out {afile}: is a file, expected a folder")
    one_error(cli("sweep", DATA / "sweep" / "grid.yaml", "--out", afile / "s"), 2, f"{afile} is a file, not a folder")
    one_error(cli("report", "--quick", "--out", afile), 2, f"error: --out {afile}: is a file, expected a folder")
    one_error(cli("graph", SCENARIOS / "hover_pd.yaml", "-o", afile / "g.svg"), 2, f"error: -o {afile / 'g.svg'}: {afile} is a file, not a folder")
    one_error(cli("fmu", "build", "--out", afile), 2, f"error: --out {afile}: is a file, expected a folder")
    one_error(cli("scenarios", "--copy", "hover_pd", afile / "x.yaml"), 2, f"error: DEST {afile / 'x.yaml'}: {afile} is a file, not a folder")
    assert sorted(tmp_path.iterdir()) == [afile]


# -- arguments and the summary of quadform run -------------------------------------------------
@pytest.mark.parametrize("port", ["70000", "0", "-1", "http"])
def test_live_port_out_of_range_is_exit_2(port):
    r = cli(*RUN, "--live", "--live-port", port)
    shown = repr(port) if not port.lstrip("-").isdigit() else port
    one_error(r, 2, f"error: quadform run: argument --live-port: {shown}: expected a TCP port 1..65535")


def test_sweep_workers_must_be_positive():
    one_error(cli("sweep", DATA / "sweep" / "grid.yaml", "--workers", "0"), 2, "--workers", "expected an integer >= 1, got 0")


def test_a_formation_naming_a_controller_as_its_plant_is_a_located_error(tmp_path):
    text = (SCENARIOS / "paper_iv_a.yaml").read_text().replace("plant: f1.plant,", "plant: f1.ctrl,")
    (tmp_path / "bad.yaml").write_text(text)
    line = 1 + text.splitlines().index(next(ln for ln in text.splitlines() if "plant: f1.ctrl," in ln))
    r = cli("run", tmp_path / "bad.yaml", "--set", "time.stop=0.1")
    one_error(r, 2, f"bad.yaml:{line}: formation.plant: block 'f1.ctrl' (ProposedController) has no output 'q'; "
                    "a follower's plant must output q (read by the summary)")
    assert r.stdout == ""


def test_a_formation_without_a_sensor_summarizes_what_it_can(tmp_path):
    text = (SCENARIOS / "paper_iv_a.yaml").read_text().replace("sensor: f1.sensor, ", "")
    (tmp_path / "nosensor.yaml").write_text(text)
    r = cli("run", tmp_path / "nosensor.yaml", "--set", "time.stop=0.1", "--summary", tmp_path / "s.json")
    assert r.returncode == 0, r.stderr
    assert "None" not in r.stdout and "scenario paper_iv_a: t_end = 0.1 s" in r.stdout
    r1 = json.loads((tmp_path / "s.json").read_text())["followers"]["R1"]
    assert "rms_e1" not in r1 and "max_tilt_deg" in r1


def test_a_summary_that_fails_on_the_run_values_is_exit_1(tmp_path):
    """A section's summarize that raises (after a clean load): the run ran, its summary did not."""
    code = (
        "import sys\n"
        "from quadform import plugins\n"
        "from quadform.cli import main\n"
        "class Boom:\n"
        "    key = 'boom'\n"
        "    schema = {}\n"
        "    def load(self, value, loc, built): return value\n"
        "    def summarize(self, loaded, result, scenario): raise RuntimeError('no metric for this run')\n"
        "plugins.register(plugins.SECTIONS, 'boom', Boom())\n"
        "sys.exit(main(sys.argv[1:]))\n")
    sc = tmp_path / "boom.yaml"
    sc.write_text((SCENARIOS / "hover_pd.yaml").read_text() + "\nboom: {}\n")
    r = subprocess.run([sys.executable, "-c", code, "run", str(sc), "--set", "time.stop=0.1", "--out", str(tmp_path / "b.mcap")],
                       capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=600)
    one_error(r, 1, "error: the run completed but its summary failed: RuntimeError: no metric for this run",
              f"log kept in {tmp_path / 'b.mcap'}")
    assert "None" not in r.stdout
    assert read_back(tmp_path / "b.mcap").result.t.size > 0
