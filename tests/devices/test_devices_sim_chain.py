"""The simulated devices chained as the sim cell chains them, through the real drivers."""

from __future__ import annotations

import time

import pytest
from devices_helpers import wait_for

from pbd.devices.robotiq import ROBOTIQ_2F85, RobotiqGripper
from pbd.devices.sim.robotiq import RobotiqSimulator, SimObject
from pbd.devices.sim.tactile import TactileSimulator
from pbd.devices.tactile import TactileSensor


@pytest.fixture
def cell():
    gripper_sim = RobotiqSimulator(ROBOTIQ_2F85, activation_s=0.02)
    tactile_sim = TactileSimulator(gripper_sim.contact_force_n, noise_pa=20.0, seed=2)
    gripper = RobotiqGripper.open(gripper_sim.serve("pty"))
    sensor = TactileSensor.open(tactile_sim.serve("pty"))
    sensor.tare(0.03)
    yield gripper_sim, gripper, sensor
    sensor.close()
    gripper.close()
    tactile_sim.stop()
    gripper_sim.stop()


def test_tactile_feels_the_gripper_contact(cell):
    sim, gripper, sensor = cell
    sim.set_object(SimObject(0.04, stiffness_n_per_m=10000))
    gripper.grasp(0.0, 0.15, 30.0)
    wait_for(lambda: gripper.status().object_detected, what="contact")
    mark = sensor.latest().seq
    wait_for(lambda: sensor.latest().seq > mark + 60, what="samples in contact")
    assert sensor.window(0.05).mean_force_n == pytest.approx(sim.contact_force_n(), rel=0.05)


def test_fragile_object_is_never_squeezed_past_its_maximum(cell):
    sim, gripper, sensor = cell
    fragile = SimObject(0.03, stiffness_n_per_m=5000, max_force_n=30.0)
    sim.set_object(fragile)
    gripper.grasp(0.0, 0.02, 200.0)  # the gripper alone would crush it
    deadline = time.monotonic() + 5.0
    while sensor.latest().force_n < 0.5 * fragile.max_force_n:
        assert time.monotonic() < deadline, "no contact felt"
        time.sleep(0.001)
    gripper.stop()
    gripper.move(ROBOTIQ_2F85.stroke_m, 0.15)
    wait_for(lambda: sim.contact_force_n() == 0.0, what="release")
    assert 0.5 * fragile.max_force_n <= fragile.peak_force_n < fragile.max_force_n
    assert not fragile.crushed
