"""Kill -9 campaign: runs killed at random and at injected points, resumed (and killed again while resuming) until
they finish; each must end with the same events and summary as an uninterrupted run of the same config.

    python benchmarks/kill_campaign.py                      # 20 ball-throw runs, 3 grasping runs, 1 human-oracle run
    python benchmarks/kill_campaign.py --ball 3 --grasp 0   # a small campaign (the slow test runs this)

Each run is a ``prefgrasp run`` process. How it is killed (``SIGKILL``, nothing can be cleaned up):

* ``random``: at a random moment of the run;
* ``checkpoint``: inside a checkpoint write (after the arrays, before the JSON; the process kills itself there);
* ``torn-line``: half-way through writing an event line;
* ``after-answer``: just after an answer was fsynced;
* ``workers``: two trials in two worker processes, the parent killed at a random moment (its workers must die with
  it: none may be left running);
* ``human``: the web oracle, answered over HTTP by a scripted person, killed while a question is open.

After each kill the run is resumed; a resume is itself killed at a random moment with probability ``--resume-kill``
(at least one resume per kind is), then resumed again, until a resume finishes. "Identically": every event of the
log (wall-clock fields and checksums aside, as in the golden check) and ``summary.json`` (provenance aside) equal
those of the uninterrupted run, so nothing was lost, doubled or changed. The last line reads
``N killed, M resumed identically``; the exit status is 1 unless M = N.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BALL = ["rollouts=24", "evaluation.every=12", "evaluation.contexts=4", "init.rollouts=5", "checkpoint_every=6"]
GRASP = ["rollouts=8", "trials=1", "workers=1", "evaluation.every=8", "checkpoint_every=3"]
KINDS = ("random", "checkpoint", "torn-line", "after-answer")
_NOT_COMPARED = {"time", "query_wait_s", "shown_s", "wall_s", "elapsed_s", "seconds", "provenance", "chk"}


# ------------------------------------------------------------------------------------------- the child process --
def _child(kind: str, argv: list[str]) -> int:
    """``prefgrasp ARGV`` in this process, killing itself with SIGKILL at the injected point ``kind``."""
    from prefgrasp_core import cli, experiment
    from prefgrasp_core.runs import events

    nth = int(os.environ.get("KILL_AT", "1"))
    count = [0]

    def die() -> None:
        os.kill(os.getpid(), signal.SIGKILL)

    if kind == "checkpoint":
        original = experiment.write_checkpoint

        def write_checkpoint(directory, rollouts, meta, arrays):
            count[0] += 1
            if count[0] == nth:
                import numpy as np

                directory.mkdir(parents=True, exist_ok=True)
                np.savez(str(directory / f"rollout-{rollouts:06d}.npz"), **arrays)  # the arrays, not the JSON
                die()
            return original(directory, rollouts, meta, arrays)

        experiment.write_checkpoint = write_checkpoint  # type: ignore[assignment]
    elif kind in ("torn-line", "after-answer"):
        original_append = events.EventLog.append

        def append(self, type, sync=False, **fields):
            new = not self.replaying
            if new and kind == "torn-line":
                count[0] += 1
                if count[0] == nth:
                    self._fh.write(f'{{"seq": {self.seq}, "type": "{type}", "half')
                    self._fh.flush()
                    die()
            event = original_append(self, type, sync=sync, **fields)
            if new and kind == "after-answer" and type == "answer":
                count[0] += 1
                if count[0] == nth:
                    die()
            return event

        events.EventLog.append = append  # type: ignore[method-assign]
    return cli.main(argv)


# ------------------------------------------------------------------------------------------------ the campaign --
_STDERR: list[Path] = []


def _prefgrasp(args: list[str], kind: str | None = None, kill_at: int = 1) -> subprocess.Popen:
    """``prefgrasp ARGS`` as a child process (its stderr in a file: :func:`_stderr`)."""
    env = {**os.environ, "KILL_AT": str(kill_at), "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, __file__, "--child", kind or "none", "--", *args]
    err = Path(tempfile.mkstemp(prefix="prefgrasp-stderr-")[1])
    _STDERR.append(err)
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=err.open("wb"))
    proc.stderr_path = err  # type: ignore[attr-defined]
    return proc


def _stderr(proc: subprocess.Popen) -> str:
    return Path(proc.stderr_path).read_text(errors="replace")[-2000:]  # type: ignore[attr-defined]


def _set(sets: list[str]) -> list[str]:
    return [a for s in sets for a in (["--set", s] if "=" in s else [s])]


def _kill_after(proc: subprocess.Popen, seconds: float) -> bool:
    """SIGKILL ``proc`` after ``seconds`` unless it ended before; whether it was killed."""
    try:
        proc.wait(timeout=seconds)
        return False
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        return True


def _canonical(obj):
    if isinstance(obj, dict):
        return {k: _canonical(v) for k, v in obj.items() if k not in _NOT_COMPARED}
    if isinstance(obj, list):
        return [_canonical(v) for v in obj]
    return obj


def _record(run_dir: Path) -> dict:
    """{trial directory: (canonical events, canonical summary)} of a finished run."""
    out = {}
    for log in sorted(run_dir.rglob("events.jsonl")):
        lines = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
        summary = json.loads((log.parent / "summary.json").read_text())
        out[str(log.parent.relative_to(run_dir))] = (_canonical(lines), _canonical(summary))
    return out


def _workers_alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            os.kill(pid, 0)
            stat = Path(f"/proc/{pid}/stat").read_text()
            if stat.split(")")[-1].split()[0] != "Z":
                alive.add(pid)
        except (OSError, IndexError):
            pass
    return alive


def _children(pid: int) -> set[int]:
    """The pool's worker processes among ``pid``'s children (not its resource tracker or a git call)."""
    try:
        children = {int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()}
    except OSError:
        return set()
    workers = set()
    for child in children:
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                workers.add(child)
        except OSError:
            pass
    return workers


class Campaign:
    def __init__(self, workdir: Path, rng: random.Random, resume_kill: float):
        self.workdir = workdir
        self.rng = rng
        self.resume_kill = resume_kill
        self.kills = {"run": 0, "resume": 0, "checkpoint": 0, "torn-line": 0, "after-answer": 0, "question-open": 0}
        self.killed_runs = 0
        self.identical = 0
        self.orphans = 0
        self.lines: list[str] = []

    def reference(self, name: str, config: str, sets: list[str]) -> tuple[Path, float]:
        out = self.workdir / f"{name}-ref"
        t0 = time.perf_counter()
        proc = _prefgrasp(["run", config, "--out", str(out), "--quiet", *_set(sets)])
        if proc.wait() != 0:
            raise RuntimeError(f"reference run {name} failed: {_stderr(proc)}")
        return out, time.perf_counter() - t0

    def resume_until_done(self, out: Path, duration: float, force_kill: bool) -> None:
        """Resume ``out`` until a resume finishes; the first resume is killed if ``force_kill``, later ones with
        probability ``resume_kill``."""
        for attempt in range(50):
            proc = _prefgrasp(["resume", str(out), "--quiet"])
            if (force_kill and attempt == 0) or self.rng.random() < self.resume_kill:
                if _kill_after(proc, self.rng.uniform(0.15, 0.7) * duration):
                    self.kills["resume"] += 1
                    continue
            else:
                proc.wait()
            if proc.returncode == 0:
                return
            raise RuntimeError(f"resume of {out} exited {proc.returncode}: {_stderr(proc)}")
        raise RuntimeError(f"{out} did not finish in 50 resumes")

    def run_one(self, name: str, config: str, sets: list[str], kind: str, force_resume_kill: bool) -> None:
        ref, duration = self.reference(name, config, sets)
        out = self.workdir / name
        args = ["run", config, "--out", str(out), "--quiet", *_set(sets)]
        killed = False
        orphans: set[int] = set()
        if kind in ("random", "workers"):
            proc = _prefgrasp(args)
            wait = self.rng.uniform(0.2, 0.85) * duration
            if kind == "workers":
                deadline = time.perf_counter() + wait
                workers: set[int] = set()
                while proc.poll() is None and time.perf_counter() < deadline:
                    workers |= _children(proc.pid)
                    time.sleep(0.05)
                killed = _kill_after(proc, max(0.0, deadline - time.perf_counter()))
                gone_by = time.perf_counter() + 5.0  # on a loaded machine even a killed process takes a moment
                orphans = _workers_alive(workers)
                while orphans and time.perf_counter() < gone_by:
                    time.sleep(0.1)
                    orphans = _workers_alive(workers)
                self.orphans += len(orphans)
            else:
                killed = _kill_after(proc, wait)
            self.kills["run"] += killed
        else:
            at = self.rng.randint(1, {"checkpoint": 2, "torn-line": 50, "after-answer": 12}[kind])
            proc = _prefgrasp(args, kind=kind, kill_at=at)
            proc.wait()
            killed = proc.returncode == -signal.SIGKILL
            self.kills[kind] += killed
        if not killed:
            self.lines.append(f"{name}: {kind}: finished before the kill; not counted")
            return
        if not (out / "config.toml").exists():  # killed while starting: nothing to resume, a new run is the answer
            self.lines.append(f"{name}: {kind}: killed before it wrote its config; not counted")
            return
        self.killed_runs += 1
        self.resume_until_done(out, duration, force_resume_kill)
        same = _record(out) == _record(ref)
        self.identical += same and not orphans
        verdict = "resumed identically" if same else "DIFFERS from the uninterrupted run"
        extra = f", {len(orphans)} workers left running" if orphans else ""
        self.lines.append(f"{name}: {kind}: {verdict}{extra}")

    def human(self, name: str, config: str, sets: list[str]) -> None:
        """The web oracle answered by a scripted person; killed while question ``k`` is open, resumed, answered."""
        from prefgrasp_webui.client import WebOracleClient, answer_all

        def rule(q):
            return ("first", "second", "equal", "first", "skip")[q["id"] % 5]

        def answered_run(args, stop_at=None):
            proc = _prefgrasp(args)
            client = WebOracleClient.from_run_dir(out_of(args), timeout_s=120, stop=lambda: proc.poll() is not None)
            if stop_at is None:
                answer_all(client, rule, stop=lambda: proc.poll() is not None)
                proc.wait()
                return proc, None
            last = None
            deadline = time.monotonic() + 600
            while proc.poll() is None:  # answer up to question stop_at, then leave it open and kill the run
                if time.monotonic() > deadline:
                    proc.send_signal(signal.SIGKILL)
                    raise RuntimeError(f"{name}: question {stop_at} was not reached within 600 s (last: {last})")
                status, data = client.question(after=last, wait_s=0.5)
                if status == 200 and data["status"] == "question" and data["question"]["id"] != last:
                    q = data["question"]
                    if q["id"] == stop_at:
                        time.sleep(0.3)
                        proc.send_signal(signal.SIGKILL)
                        proc.wait()
                        return proc, q
                    time.sleep(float(data.get("min_view_s") or 0.0))  # the server refuses answers given unseen
                    status, reply = client.answer(q["id"], rule(q))
                    if status != 200:
                        proc.send_signal(signal.SIGKILL)
                        raise RuntimeError(f"{name}: answer to question {q['id']} refused ({status}): {reply}")
                    last = q["id"]
            raise RuntimeError(f"{name}: the run ended before question {stop_at}: {_stderr(proc)}")

        def out_of(args):
            return Path(args[args.index("--out") + 1])

        sets = [*sets, "oracle.type=web", "oracle.port=0"]
        ref = self.workdir / f"{name}-ref"

        def cli(out):
            return ["run", config, "--out", str(out), "--quiet", *_set(sets)]

        proc, _ = answered_run(cli(ref))
        if proc.returncode != 0:
            raise RuntimeError(f"reference human run failed: {_stderr(proc)}")
        out = self.workdir / name
        proc, open_question = answered_run(cli(out), stop_at=self.rng.randint(3, 8))
        self.kills["question-open"] += 1
        self.killed_runs += 1
        (out / "webui.url").unlink(missing_ok=True)  # the killed server's address: the resume writes its own
        resume = _prefgrasp(["resume", str(out), "--quiet"])
        seen = answer_all(
            WebOracleClient.from_run_dir(out, timeout_s=120, stop=lambda: resume.poll() is not None),
            rule,
            stop=lambda: resume.poll() is not None,
        )
        resume.wait()
        asked_again = bool(seen) and seen[0]["id"] == open_question["id"]
        same = resume.returncode == 0 and _record(out) == _record(ref)
        self.identical += same and asked_again
        verdict = "resumed identically" if same else "DIFFERS from the uninterrupted run"
        self.lines.append(
            f"{name}: human, killed with question {open_question['id']} open: {verdict}; the open question was "
            f"{'asked again first' if asked_again else 'NOT asked again first'}"
        )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--child", help=argparse.SUPPRESS)
    p.add_argument("--ball", type=int, default=20, help="ball-throw runs (default 20)")
    p.add_argument("--grasp", type=int, default=3, help="grasping runs (default 3; need prefgrasp-grasping, mujoco)")
    p.add_argument("--human", type=int, default=1, help="web-oracle runs killed with a question open (default 1)")
    p.add_argument("--resume-kill", type=float, default=0.3, help="probability that a resume is killed too")
    p.add_argument("--seed", type=int, default=0, help="seed of the kill times")
    p.add_argument("--offset", type=int, default=0, help="number of the first run (to split a campaign in shards)")
    p.add_argument("--workdir", help="where the runs go (default: a temporary directory, removed)")
    p.add_argument("rest", nargs=argparse.REMAINDER)
    args = p.parse_args(argv)
    if args.child:
        rest = args.rest[1:] if args.rest[:1] == ["--"] else args.rest
        return _child(args.child, rest)
    rng = random.Random(args.seed)
    try:
        return _campaign(args, rng)
    finally:
        for path in _STDERR:
            path.unlink(missing_ok=True)


def _campaign(args, rng: random.Random) -> int:
    with tempfile.TemporaryDirectory(prefix="kill-campaign-") as tmp:
        workdir = Path(args.workdir) if args.workdir else Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        c = Campaign(workdir, rng, args.resume_kill)
        t0 = time.perf_counter()
        for i in range(args.offset, args.offset + args.ball):
            # every fifth run from the fifth: two trials in two workers; the others by turns of KINDS
            kind = "workers" if i >= len(KINDS) and (i - len(KINDS)) % 5 == 0 else KINDS[i % len(KINDS)]
            sets = [*BALL, f"seed={100 + i}"]
            if kind == "workers":
                sets += ["trials=2", "workers=2"]
            c.run_one(f"ball-{i}", "examples/ball_throw.toml", sets, kind, force_resume_kill=i % 3 == 0)
            print(c.lines[-1], flush=True)
        for i in range(args.offset, args.offset + args.grasp):
            sets = [*GRASP, f"seed={i}", "--variant", "ours"]
            kind = ("random", "checkpoint", "after-answer")[i % 3]
            c.run_one(f"grasp-{i}", "tests/golden/configs/grasp_known.toml", sets, kind, force_resume_kill=i == 0)
            print(c.lines[-1], flush=True)
        for i in range(args.offset, args.offset + args.human):
            c.human(
                f"human-{i}", "examples/ball_throw.toml", [*BALL, "rollouts=10", "evaluation.every=10", f"seed={i}"]
            )
            print(c.lines[-1], flush=True)
        kills = ", ".join(f"{n} {k}" for k, n in c.kills.items() if n)
        print(
            f"{sum(c.kills.values())} kills ({kills}); {c.orphans} workers outlived their parent; "
            f"{time.perf_counter() - t0:.0f} s"
        )
        print(f"{c.killed_runs} killed, {c.identical} resumed identically")
        return 0 if c.identical == c.killed_runs else 1


if __name__ == "__main__":
    sys.exit(main())
