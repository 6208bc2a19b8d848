"""The Robotiq 2F driver against the Modbus RTU emulator over a real pty."""

from __future__ import annotations

import pytest

from pbd.devices import DeviceTimeout
from pbd.devices.gripper import Gripper, wait_motion
from pbd.devices.link import open_device
from pbd.devices.modbus import ModbusException, ModbusRtuClient, with_crc
from pbd.devices.robotiq import (
    INPUT_REGISTERS,
    ROBOTIQ_2F85,
    ROBOTIQ_2F140,
    RobotiqGripper,
    RobotiqRegisters,
)
from pbd.devices.sim.robotiq import RobotiqSimulator, SimObject

# Request frames printed in Robotiq's 2F-85/2F-140 manual (Modbus RTU examples).
MANUAL_FRAMES = [
    "09 10 03 E8 00 03 06 00 00 00 00 00 00 73 30",  # clear rACT
    "09 10 03 E8 00 03 06 01 00 00 00 00 00 72 E1",  # set rACT
    "09 03 07 D0 00 01 85 CF",  # read gripper status
    "09 10 03 E8 00 03 06 09 00 00 FF FF FF 42 29",  # close, full speed and force
]


@pytest.mark.parametrize("frame", MANUAL_FRAMES)
def test_frames_match_the_manual(frame):
    raw = bytes.fromhex(frame)
    assert with_crc(raw[:-2]) == raw


def test_driver_writes_the_manual_bytes():
    sent = []

    class Recorder:
        url = "recorder"

        def reset_input(self):
            pass

        def write(self, data):
            sent.append(data.hex(" ").upper())

        def read_some(self, timeout):
            return with_crc(bytes.fromhex("09 10 03 E8 00 03"))

    gripper = RobotiqGripper(Recorder(), ROBOTIQ_2F85)
    gripper.grasp(0.0, 0.150, 235.0)
    assert sent == [MANUAL_FRAMES[3]]


@pytest.fixture(params=[ROBOTIQ_2F85, ROBOTIQ_2F140], ids=lambda m: m.name)
def rig(request):
    sim = RobotiqSimulator(request.param, activation_s=0.05)
    url = sim.serve("pty")
    gripper = RobotiqGripper.open(url, request.param)
    yield sim, gripper
    gripper.close()
    sim.stop()


def test_implements_the_gripper_interface(rig):
    _, gripper = rig
    assert isinstance(gripper, Gripper)
    status = gripper.status()
    assert status.activated and status.fault is None
    assert status.width_m == pytest.approx(gripper.model.stroke_m)


def test_move_reaches_the_width(rig):
    sim, gripper = rig
    gripper.move(0.04, 0.2)
    assert gripper.status().moving
    status = wait_motion(gripper, timeout_s=3)
    assert status.width_m == pytest.approx(0.04, abs=gripper.model.stroke_m / 255)
    assert not status.object_detected
    assert sim.width_m == pytest.approx(status.width_m, abs=gripper.model.stroke_m / 255)


def test_grasp_detects_the_object_and_limits_force(rig):
    sim, gripper = rig
    obj = SimObject(width_m=0.03, stiffness_n_per_m=50000, max_force_n=45.0)
    sim.set_object(obj)
    gripper.grasp(0.0, 0.05, 40.0)
    status = wait_motion(gripper, timeout_s=3)
    assert status.object_detected
    assert status.width_m == pytest.approx(0.03, abs=0.002)
    assert status.force_n == pytest.approx(40.0, abs=6.0)
    assert not obj.crushed
    assert obj.peak_force_n <= gripper.model.count_to_force(gripper.model.force_to_count(40.0))
    gripper.move(gripper.model.stroke_m, 0.2)
    wait_motion(gripper, timeout_s=3)
    assert sim.contact_force_n() == 0.0


def test_missed_grasp_closes_fully(rig):
    _sim, gripper = rig
    gripper.grasp(0.0, 0.25, 20.0)
    status = wait_motion(gripper, timeout_s=3)
    assert not status.object_detected and status.width_m == pytest.approx(0.0, abs=1e-3)


def test_stop_halts_the_fingers(rig):
    sim, gripper = rig
    gripper.move(0.0, 0.02)
    gripper.stop()
    assert not gripper.status().moving
    width = sim.width_m
    assert width > 0.0


def test_action_before_activation_reports_a_fault():
    sim = RobotiqSimulator(activation_s=0.05)
    url = sim.serve("pty")
    try:
        gripper = RobotiqGripper.open(url, activate=False)
        gripper._write(0x08, 200, 255, 255)
        status = gripper.status()
        assert status.fault and "activation" in status.fault and not status.activated
        gripper.activate()
        assert gripper.status().fault is None
        gripper.close()
    finally:
        sim.stop()


def test_modbus_exception_garbage_and_silence():
    sim = RobotiqSimulator(activation_s=0.0)
    url = sim.serve("pty")
    try:
        link = open_device(url)
        client = ModbusRtuClient(link, 9, timeout_s=0.1)
        with pytest.raises(ModbusException) as err:
            client.read_holding_registers(0x0100, 2)
        assert err.value.code == 2
        link.write(b"\x01\x02\x09\x77\xff")
        regs = RobotiqRegisters.from_registers(client.read_input_registers(INPUT_REGISTERS, 3))
        assert regs.position == 0
        other = ModbusRtuClient(link, 3, timeout_s=0.05, retries=1)
        with pytest.raises(DeviceTimeout):
            other.read_input_registers(INPUT_REGISTERS, 3)
        assert other.stats.timeouts == 2 and other.stats.retries == 1
        link.close()
    finally:
        sim.stop()
