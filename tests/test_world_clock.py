"""The time a roll-out reports inside MuJoCo is measured on the plan's clock: on the CPU clock it is CPU time,
so a loaded machine cannot make it exceed the plan's own CPU time."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import krex_scene
from rearrange.robots import make_robot
from rearrange.world import PhysicsOptions, World

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="needs CPU affinity")


def _roll_out_on_a_shared_core(clock):
    """Roll out a batch of candidates that hold the car still on one thread while a busy process shares this process's core;
    the reported physics time and the clock's advance over the call."""
    scene = krex_scene()
    robot = make_robot(scene)
    before = os.sched_getaffinity(0)
    core = min(before)
    busy = subprocess.Popen(
        [sys.executable, "-c", f"import os; os.sched_setaffinity(0, {{{core}}})\nwhile True: pass"],
    )
    try:
        os.sched_setaffinity(0, {core})
        time.sleep(0.3)  # the busy process is running on the core
        with World(scene, robot, PhysicsOptions(nthread=1)) as world:
            start = world.start_config()
            hold = np.zeros(world.nu)
            hold[:3] = start[:3]  # the car's pose targets: where it stands, at zero velocity
            controls = [np.tile(hold, (600, 1)) for _ in range(8)]
            t0 = clock()
            out = world.simulate(start, controls, clock=clock)
            elapsed = clock() - t0
    finally:
        os.sched_setaffinity(0, before)
        busy.kill()
        busy.wait()
    return out, elapsed


def test_cpu_clock_physics_time_is_cpu_time_within_the_plan_cpu_time():
    out, elapsed = _roll_out_on_a_shared_core(time.process_time)
    assert out.ok.all() and out.steps_simulated >= 8 * 600
    # Half the core went to the busy process, so the wall time inside MuJoCo was about twice the CPU time.
    assert 0.5 * elapsed < out.physics_seconds <= elapsed * 1.02
    assert out.thread_seconds == pytest.approx(out.physics_seconds)


def test_wall_clock_physics_time_is_wall_time():
    out, elapsed = _roll_out_on_a_shared_core(time.perf_counter)
    assert 0.5 * elapsed < out.physics_seconds <= elapsed
