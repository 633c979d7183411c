"""ibo.Client against a live `ibo serve` on loopback (a free port, a session file in a
temporary directory): it follows the events, answers the queries, sees its answers refused
when they are stale or do not fit, and exports the log."""

import csv
import io
import json
import re
import subprocess
import threading

import pytest

import ibo


class Server:
    def __init__(self, ibo_bin, directory, *args):
        self.process = subprocess.Popen(
            [str(ibo_bin), "serve", "--port", "0", "--session", str(directory / "s.sqlite"),
             *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        self.url = None
        for line in self.process.stdout:
            match = re.match(r"open (\S+)", line)
            if match:
                self.url = match.group(1)
                break
        if self.url is None:
            raise RuntimeError("ibo serve did not print its URL: " + self.process.stderr.read())
        # Keep draining stdout so that the server never blocks on a full pipe.
        threading.Thread(target=self.process.stdout.read, daemon=True).start()

    def stop(self):
        self.process.terminate()
        self.process.wait(timeout=30)


@pytest.fixture
def server(ibo_bin, tmp_path):
    s = Server(ibo_bin, tmp_path, "--env", "cartpole", "--mode", "mixture", "--episodes", "14",
               "--init", "4", "--every", "5", "--seed", "3")
    yield s
    s.stop()


def test_a_notebook_dm_answers_every_query_of_a_live_session(server, tmp_path):
    client = ibo.Client(server.url)
    session = client.session()
    assert session["mode"] == "mixture" and session["episodes"] == 14
    dim = len(session["parameters"])
    query = client.wait_for_query(timeout=120)
    assert query is not None and query.episode == 5
    assert len(query.x_best) == dim and "mixture" in query.allowed
    assert client.query().episode == 5
    # An answer that does not fit is refused (422) and the query stays open.
    with pytest.raises(ibo.ClientError) as refused:
        client.answer(ibo.Shaping([0.0] * (dim + 1)), episode=5)
    assert refused.value.status == 422
    assert client.query().episode == 5
    preferred = [i < 2 for i in range(dim)]
    outcome = client.answer(ibo.Mixture(query.x_best, preferred), episode=5)
    assert outcome["row"]["source"] == "dm" and outcome["row"]["episode"] == 5
    # The same query answered again (a second tab, a retry): 409, nothing applied twice.
    with pytest.raises(ibo.ClientError) as stale:
        client.answer(ibo.Skip(), episode=5)
    assert stale.value.status == 409
    query = client.wait_for_query(timeout=120)
    assert query.episode == 10
    outcome = client.answer(ibo.Skip())  # the open query's episode by default
    assert outcome["skipped"] is True
    assert client.wait_for_query(timeout=120) is None  # finished
    assert client.status()["phase"] == "finished"
    episodes = client.episodes()
    assert len(episodes) == 14
    assert [e["source"] for e in episodes].count("dm") == 1
    assert episodes[5]["feedback"]["kind"] == "mixture"
    assert episodes[5]["feedback"]["preferred"] == preferred
    assert episodes[10]["feedback"]["kind"] == "skip"
    assert client.episode(5) == episodes[5]
    assert len(client.rollout(5)["trace"]["steps"]) > 0
    exported = client.export("json", path=str(tmp_path / "log.json"))
    assert json.loads((tmp_path / "log.json").read_text()) == exported
    rows = list(csv.DictReader(io.StringIO(client.export("csv"))))
    assert len(rows) == 14


def test_events_start_with_the_state(server):
    client = ibo.Client(server.url)
    name, data = next(iter(client.events(timeout=60)))
    assert name == "state" and "status" in data and "history" in data


def test_a_token_is_needed_when_the_server_has_one(ibo_bin, tmp_path):
    s = Server(ibo_bin, tmp_path, "--env", "cartpole", "--episodes", "4", "--init", "3",
               "--token", "s3cret-token")
    try:
        assert "?token=s3cret-token" in s.url
        base = s.url.split("?")[0]
        with pytest.raises(ibo.ClientError) as refused:
            ibo.Client(base).session()
        assert refused.value.status == 401 and "token" in refused.value.message
        assert ibo.Client(base, token="s3cret-token").session()["episodes"] == 4
        assert ibo.Client(s.url).session()["episodes"] == 4  # the printed URL carries it
    finally:
        s.stop()


def test_an_unreachable_server_is_a_clear_error():
    with pytest.raises(ibo.IboError, match="cannot reach ibo serve"):
        ibo.Client("http://127.0.0.1:9/").state()
    with pytest.raises(ValueError, match="not an http URL"):
        ibo.Client("localhost:8080")


def test_the_client_s_queries_are_ibo_queries(server):
    """One decision maker serves a session and a server: the client's query is an ibo.Query,
    which a SimulatedDecisionMaker answers."""
    client = ibo.Client(server.url)
    query = client.wait_for_query(timeout=120)
    assert isinstance(query, ibo.Query) and query.episode == 5
    assert query.bounds == [(p["lower"], p["upper"]) for p in client.session()["parameters"]]
    dm = ibo.SimulatedDecisionMaker(ibo.Task("cartpole").x_ref, ibo.Task("cartpole"))
    outcome = client.answer(dm(query), episode=query)
    assert outcome["row"]["source"] == "dm"
    with pytest.raises(ValueError, match="not a finite number"):
        client.answer({"kind": "shaping", "x_user": [float("nan")] * len(query.bounds)}, episode=10)
