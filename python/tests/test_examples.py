"""The Python examples under examples/python run to the end."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def run(*args):
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300,
                          cwd=ROOT, check=True).stdout


def test_quickstart():
    out = run("examples/python/quickstart.py")
    assert "best return" in out and "answered queries" in out


def test_human_in_the_loop_with_the_simulated_dm():
    out = run("examples/python/human_in_the_loop.py", "--simulated")
    assert "best [" in out and "d" in out.split("sources")[1]


def test_human_in_the_loop_answered_at_the_prompt():
    # Two queries (episodes 16 and 24), three parameters each: keep, edit and prefer, keep.
    answers = "\n0.5*\n\n" * 2
    done = subprocess.run([sys.executable, "examples/python/human_in_the_loop.py"],
                          input=answers, capture_output=True, text=True, timeout=300, cwd=ROOT,
                          check=True)
    assert done.stdout.count("episode ") == 2


def test_a_typo_at_the_prompt_is_asked_again():
    # The first query's second parameter: a word, then a value outside [-1, 1], then 0.5*.
    answers = "\nfast\n9\n0.5*\n\n" + "\n0.5*\n\n"
    done = subprocess.run([sys.executable, "examples/python/human_in_the_loop.py"],
                          input=answers, capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert "'fast' is not a number; try again" in done.stdout
    assert "9.0 is outside [-1.0, 1.0]; try again" in done.stdout
    assert done.stdout.count("episode ") == 2


def test_parallel_episodes_with_a_thread_pool():
    out = run("examples/python/parallel.py", "--workers", "3", "--budget", "30")
    assert "after 30 episodes on 3 workers" in out
    sources = out.split("sources ")[1].strip()
    assert len(sources) == 30 and "d" in sources and "b" in sources
