"""Dynamixel Protocol 2.0 packets as the e-manual gives them (hardware.md B1): header, id, length, instruction,
byte stuffing and CRC-16 (poly 0x8005), written from the document and not from dynamixel-sdk, so the peer checks
the SDK's bytes rather than sharing its assumptions."""

from __future__ import annotations

from dataclasses import dataclass

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE

PING, READ, WRITE, STATUS = 0x01, 0x02, 0x03, 0x55
SYNC_READ, SYNC_WRITE, BULK_READ, BULK_WRITE = 0x82, 0x83, 0x92, 0x93

ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC = 1, 2, 3
ERR_DATA_RANGE, ERR_DATA_LENGTH, ERR_DATA_LIMIT, ERR_ACCESS = 4, 5, 6, 7

_MAX_LENGTH = 1024                 # the SDK's RXPACKET_MAX_LEN; longer length fields are line noise


# ---------------------------------------------------------------------------------------------- codec

def _crc_table(poly: int = 0x8005) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = (crc << 1) ^ poly if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16/BUYPASS (poly 0x8005, init 0, not reflected, no xor-out), as Protocol 2.0 uses it."""
    for byte in data:
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Instruction + params as sent: every FF FF FD gets an extra FD so it cannot read as a header."""
    return body.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def unstuff(body: bytes) -> bytes:
    return body.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def encode_packet(dxl_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A whole packet: header, id, length of the stuffed body + CRC, stuffed body, CRC low byte first."""
    body = stuff(bytes([instruction]) + bytes(params))
    head = HEADER + bytes([dxl_id]) + (len(body) + 2).to_bytes(2, "little")
    return head + body + crc16(head + body).to_bytes(2, "little")


def status_packet(dxl_id: int, error: int = 0, params: bytes = b"") -> bytes:
    return encode_packet(dxl_id, STATUS, bytes([error]) + bytes(params))


@dataclass(frozen=True)
class Packet:
    """One decoded packet; `params` are unstuffed; `crc_ok` False when the CRC did not match."""

    id: int
    instruction: int
    params: bytes
    crc_ok: bool = True


def decode_packets(buffer: bytearray) -> list[Packet]:
    """Every complete packet in `buffer`, which is consumed; junk before a header and a partial tail stay behind."""
    packets = []
    while True:
        start = buffer.find(HEADER)
        if start < 0:
            del buffer[: max(0, len(buffer) - 3)]      # keep a header that may be arriving
            return packets
        del buffer[:start]
        if len(buffer) < 7:
            return packets
        length = int.from_bytes(buffer[5:7], "little")
        if not 3 <= length <= _MAX_LENGTH:
            del buffer[:1]
            continue
        total = 7 + length
        if len(buffer) < total:
            return packets
        raw = bytes(buffer[:total])
        del buffer[:total]
        crc_ok = crc16(raw[:-2]) == int.from_bytes(raw[-2:], "little")
        body = unstuff(raw[7:-2])
        packets.append(Packet(raw[4], body[0], body[1:], crc_ok))
