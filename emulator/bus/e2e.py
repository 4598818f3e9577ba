"""End-to-end protection of the 10 ms frames: CRC-8/SAE-J1850 in byte 7 and a 4-bit alive counter."""

from __future__ import annotations

from crccheck.crc import Crc8SaeJ1850

CRC_BYTE = 7
COUNTER_MODULUS = 16


def crc8(data: bytes | bytearray) -> int:
    """CRC-8/SAE-J1850: poly 0x1D, init 0xFF, xor-out 0xFF, not reflected (check "123456789" -> 0x4B)."""
    return int(Crc8SaeJ1850.calc(bytes(data)))


def seal(payload: bytearray) -> bytearray:
    """Write the CRC of bytes 0-6 into byte 7; returns ``payload``."""
    payload[CRC_BYTE] = crc8(payload[:CRC_BYTE])
    return payload


def crc_ok(payload: bytes | bytearray) -> bool:
    return len(payload) > CRC_BYTE and payload[CRC_BYTE] == crc8(payload[:CRC_BYTE])


def counter_step(previous: int, current: int) -> int:
    """How far the alive counter advanced, 0..15 (1 is the only good step)."""
    return (current - previous) % COUNTER_MODULUS
