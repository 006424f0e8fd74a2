"""deskorg.web.health.SharedCheck: one check in flight, shared; each probe's deadline from its own arrival."""

from __future__ import annotations

import asyncio
import threading

import pytest

pytest.importorskip("anyio")

from deskorg.web.health import SharedCheck  # noqa: E402


async def _until(cond, seconds: float = 20.0):
    for _ in range(int(seconds / 0.01)):
        if cond():
            return
        await asyncio.sleep(0.01)
    raise AssertionError("condition not met in time")


def test_probes_arriving_during_a_check_share_it():
    calls = []

    def check():
        calls.append(1)
        for _ in range(2000):  # held until all 30 probes wait: no timing decides who shares
            if shared.waiting == 30:
                break
            threading.Event().wait(0.01)
        return None

    shared = SharedCheck(check, 30.0)

    async def main():
        return await asyncio.gather(*(shared.probe() for _ in range(30)))

    assert asyncio.run(main()) == [None] * 30 and len(calls) == 1
    assert not shared.running and shared.waiting == 0


def test_a_late_probe_waits_its_own_deadline_for_the_check_still_running():
    calls, release = [], threading.Event()

    def check():
        calls.append(1)
        release.wait(20)
        return None

    shared = SharedCheck(check, 1.0)

    async def main():
        early = await shared.probe()
        assert "did not finish within 1 s" in early and shared.running
        late = asyncio.ensure_future(shared.probe())
        await _until(lambda: shared.waiting == 1)
        release.set()
        return await late

    assert asyncio.run(main()) is None
    assert len(calls) == 1  # the late probe joined the overrunning check, no second one behind it


def test_a_check_that_raises_answers_why_and_the_next_probe_checks_again():
    answers = iter([RuntimeError("disk gone"), None])

    def check():
        a = next(answers)
        if isinstance(a, Exception):
            raise a
        return a

    shared = SharedCheck(check, 5.0)

    async def main():
        return await shared.probe(), await shared.probe()

    first, second = asyncio.run(main())
    assert first == "the health check failed: RuntimeError: disk gone" and second is None


def test_a_check_left_running_by_a_finished_event_loop_does_not_answer_the_next_loop():
    release = threading.Event()
    shared = SharedCheck(lambda: release.wait(20) and "stuck", 0.05)
    assert "did not finish" in asyncio.run(shared.probe())  # that loop's shutdown abandons its check
    release.set()
    shared.check = lambda: None
    assert asyncio.run(shared.probe()) is None
