"""CRC-8/SAE-J1850 and the alive counter, against an independent bitwise CRC, crccheck and hand-made
vectors."""

from __future__ import annotations

import random

import pytest
from crccheck.crc import Crc8SaeJ1850

from emulator.bus import e2e


def _crc_bitwise(data: bytes) -> int:
    """CRC-8/SAE-J1850 the slow way: poly 0x1D, init 0xFF, MSB first, no reflection, xor-out 0xFF."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def test_standard_check_value():
    assert e2e.crc8(b"123456789") == 0x4B == _crc_bitwise(b"123456789")


@pytest.mark.parametrize("data", [b"\x00" * 7, b"\xff" * 7, bytes(range(7)), b"\x10\x27\x00\x00\x00\x00\x05"])
def test_matches_the_bitwise_definition(data):
    assert e2e.crc8(data) == _crc_bitwise(data)


@pytest.mark.parametrize("seed", range(5))
def test_matches_crccheck(seed):
    """The table-driven CRC against crccheck's CRC-8/SAE-J1850 on random frames of every length."""
    rng = random.Random(seed)
    for n in range(17):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert e2e.crc8(data) == Crc8SaeJ1850.calc(data)


def test_empty_and_zero_vectors():
    assert e2e.crc8(b"") == 0x00  # init 0xFF, xor-out 0xFF
    assert e2e.crc8(b"\x00") == _crc_bitwise(b"\x00") == 0x3B


def test_seal_and_check():
    payload = e2e.seal(bytearray(b"\x10\x27\x00\x00\x00\x00\x05\x00"))
    assert e2e.crc_ok(payload)
    payload[0] ^= 0x01
    assert not e2e.crc_ok(payload)


@pytest.mark.parametrize(("prev", "cur", "step"), [(0, 1, 1), (15, 0, 1), (7, 7, 0), (3, 5, 2), (0, 15, 15)])
def test_counter_step_wraps_mod_16(prev, cur, step):
    assert e2e.counter_step(prev, cur) == step
