"""swarm.runtime.parallel: the worker count never exceeds the cores, and a --dask address is probed
within a bounded time and refused in one line when it is not a dask scheduler (issue 20:
a web server's "HTTP/1.1 400" was read as a 3 EiB frame, a closed port took 33 s)."""

import http.server
import socket
import threading

import pytest

from swarm.cli import main
from swarm.runtime.parallel import PROBE_TIMEOUT, SchedulerError, check_scheduler, n_workers

FAST = ["--refine", "none", "--no-figures"]


def test_workers_are_capped_at_the_cores(capsys, tmp_path, monkeypatch):
    from joblib import cpu_count

    cores = cpu_count()
    assert n_workers(-1) == n_workers(None) == cores
    assert n_workers(1000) == cores and n_workers(1) == 1
    import swarm.strategy.mission

    seen = {}

    def record(scenario, options=None, **k):
        seen["n_jobs"] = options.n_jobs  # the command's one MissionOptions
        raise KeyboardInterrupt  # stop before planning: only the option is looked at

    monkeypatch.setattr(swarm.strategy.mission, "plan_mission", record)
    assert main(["mission", "--out", str(tmp_path / "o"), *FAST, "--jobs", "1000"]) == 130
    err = capsys.readouterr().err
    assert f"--jobs 1000: this machine has {cores} cores; using {cores} workers" in err
    assert seen["n_jobs"] == cores
    for bad in ("0", "-2"):
        assert main(["mission", "--out", str(tmp_path / "o"), *FAST, "--jobs", bad]) == 2
        assert "--jobs: need -1 (all cores) or a whole number >= 1" in capsys.readouterr().err


@pytest.fixture()
def servers():
    """A web server (answers HTTP 400 to anything), a socket that accepts and stays silent,
    one that speaks first with HTTP junk, and a closed port."""
    web = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    threading.Thread(target=web.serve_forever, daemon=True).start()
    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen()
    junk = socket.socket()
    junk.bind(("127.0.0.1", 0))
    junk.listen()

    def speak():
        while True:
            try:
                c, _ = junk.accept()
            except OSError:
                return
            c.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
            c.close()

    threading.Thread(target=speak, daemon=True).start()
    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()
    yield {"web": f"tcp://127.0.0.1:{web.server_address[1]}",
           "silent": f"tcp://127.0.0.1:{silent.getsockname()[1]}",
           "junk": f"tcp://127.0.0.1:{junk.getsockname()[1]}",
           "closed": f"tcp://127.0.0.1:{port}"}
    web.shutdown()
    web.server_close()
    silent.close()
    junk.close()


@pytest.mark.parametrize("which, words", [
    ("web", "did not answer as a dask scheduler within 0.5 s"),
    ("silent", "did not answer as a dask scheduler within 0.5 s"),
    ("junk", "answered, but not as a dask scheduler (it sent b'HTTP/1.1')"),
    ("closed", "no dask scheduler at"),
])
def test_what_is_not_a_scheduler_is_refused(servers, which, words):
    with pytest.raises(SchedulerError, match=words.replace("(", r"\(").replace(")", r"\)")):
        check_scheduler(servers[which], timeout=0.5)
    assert PROBE_TIMEOUT <= 5.0


@pytest.mark.parametrize("address, words", [
    ("bogus", "need a scheduler address tcp://HOST:PORT"),
    ("tcp://127.0.0.1:99999", "need a scheduler address tcp://HOST:PORT"),
    ("http://127.0.0.1:8787", "unknown scheduler address scheme 'http'"),
])
def test_malformed_addresses(address, words):
    with pytest.raises(SchedulerError, match=words):
        check_scheduler(address)


def test_a_real_scheduler_passes_the_probe():
    distributed = pytest.importorskip("distributed")  # the test extra's dask
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None, protocol="tcp://") as cluster:
        assert check_scheduler(cluster.scheduler_address) == cluster.scheduler_address
        host_port = cluster.scheduler_address[len("tcp://"):]
        assert check_scheduler(host_port) == cluster.scheduler_address


@pytest.mark.parametrize("which", ["web", "closed"])
def test_the_command_refuses_before_planning_and_writes_nothing(servers, which, tmp_path,
                                                                capsys, monkeypatch):
    import swarm.planning.legs

    def boom(*a, **k):
        raise AssertionError("planning started before --dask was checked")

    monkeypatch.setattr(swarm.planning.legs, "plan_leg", boom)
    out = tmp_path / "o"
    assert main(["mission", "--out", str(out), *FAST, "--dask", servers[which]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("fireswarm: error: --dask: ") and err.count("\n") == 1
    assert not out.exists()


def test_dask_with_nothing_to_run_on_it_is_refused(tmp_path, capsys):
    # issue 20: `mission --no-dispatch --dask tcp://127.0.0.1:1` exited 0, --dask ignored
    assert main(["mission", "--out", str(tmp_path / "o"), *FAST, "--no-dispatch", "--dask",
                 "tcp://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "--dask: with --no-dispatch and --order given nothing runs on a scheduler" in err
    assert not (tmp_path / "o").exists()
