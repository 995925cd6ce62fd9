"""MAVLink FTP (https://mavlink.io/en/services/ftp.html) served by the SITL's camera component:
its stills, read-only, so that a ground station can fetch a photo over the MAVLink link itself
(CAMERA_IMAGE_CAPTURED.file_url ``mftp://[;comp=100]/IMG_nnnn.jpg``) instead of over HTTP.

Implemented: OpenFileRO, ReadFile, BurstReadFile, TerminateSession, ResetSessions,
ListDirectory and CalcFileCRC32, on the flat folder of stills (no sub-folders, no ``..``); every
write opcode is refused (NAK FileProtected), an unknown one is NAK UnknownCommand. Replies carry
the request's sequence number + 1 and its opcode in ``req_opcode``, as the protocol says.
"""

from __future__ import annotations

import logging
import struct
import zlib
from pathlib import Path
from typing import Any

__all__ = ["FtpServer", "ftp_url"]

log = logging.getLogger(__name__)

_HEADER = struct.Struct(
    "<HBBBBBxI"
)  # seq, session, opcode, size, req_opcode, burst_complete, offset
_DATA_MAX = 251 - _HEADER.size  # 239 bytes of data per message

# opcodes
_TERMINATE, _RESET, _LIST, _OPEN_RO, _READ = 1, 2, 3, 4, 5
_CRC32, _BURST = 14, 15
_WRITES = (6, 7, 8, 9, 10, 11, 12, 13)  # create, write, remove, mkdir, rmdir, open-wo, ...
_ACK, _NAK = 128, 129
# NAK error codes
_FAIL, _INVALID_SESSION, _NO_SESSIONS, _EOF, _UNKNOWN, _PROTECTED, _NOT_FOUND = 1, 4, 5, 6, 7, 9, 10
_MAX_SESSIONS = 4


def ftp_url(component_id: int, name: str) -> str:
    """The file URL of a still on the component's MAVLink FTP (``mftp://[;comp=N]/name``)."""
    return f"mftp://[;comp={component_id}]/{name}"


class FtpServer:
    """Serve the files of ``folder`` over MAVLink FTP through ``mav`` (a pymavlink MAVLink)."""

    def __init__(self, folder: Path, mav: Any) -> None:
        self.folder = folder
        self.mav = mav
        self._sessions: dict[int, bytes] = {}
        self.requests = 0  # FTP requests answered

    def handle(self, m: Any) -> None:
        """Answer one FILE_TRANSFER_PROTOCOL message addressed to this component."""
        payload = bytes(m.payload)
        if len(payload) < _HEADER.size:
            return
        seq, session, opcode, size, _req, _burst, offset = _HEADER.unpack_from(payload)
        data = payload[_HEADER.size : _HEADER.size + min(size, _DATA_MAX)]
        self.requests += 1
        reply = _Reply(self, m, seq, session, opcode, offset)
        if opcode == _OPEN_RO:
            self._open(reply, data)
        elif opcode in (_READ, _BURST):
            content = self._sessions.get(session)
            if content is None:
                reply.nak(_INVALID_SESSION)
            elif opcode == _READ:
                self._read(reply, content, offset, size)
            else:
                self._burst(reply, content, offset)
        elif opcode == _TERMINATE:
            if self._sessions.pop(session, None) is None:
                reply.nak(_INVALID_SESSION)
            else:
                reply.ack()
        elif opcode == _RESET:
            self._sessions.clear()
            reply.ack()
        elif opcode == _LIST:
            self._list(reply, data, offset)
        elif opcode == _CRC32:
            content_or_none = self._file(data)
            if content_or_none is None:
                reply.nak(_NOT_FOUND)
            else:
                reply.ack(struct.pack("<I", zlib.crc32(content_or_none) & 0xFFFFFFFF))
        elif opcode in _WRITES:
            reply.nak(_PROTECTED)
        else:
            reply.nak(_UNKNOWN)

    def _file(self, raw_path: bytes) -> bytes | None:
        """The content of a file of the folder named by ``raw_path``; None when not one."""
        name = raw_path.split(b"\x00", 1)[0].decode("utf-8", "replace").strip().lstrip("/")
        if not name or "/" in name or "\\" in name or name in (".", ".."):
            return None
        path = self.folder / name
        try:
            return path.read_bytes() if path.is_file() else None
        except OSError:
            return None

    def _open(self, reply: _Reply, raw_path: bytes) -> None:
        content = self._file(raw_path)
        if content is None:
            reply.nak(_NOT_FOUND)
            return
        if len(self._sessions) >= _MAX_SESSIONS:
            reply.nak(_NO_SESSIONS)
            return
        session = next(i for i in range(_MAX_SESSIONS) if i not in self._sessions)
        self._sessions[session] = content
        reply.session = session
        reply.ack(struct.pack("<I", len(content)))

    def _read(self, reply: _Reply, content: bytes, offset: int, size: int) -> None:
        if offset >= len(content):
            reply.nak(_EOF)
            return
        reply.ack(content[offset : offset + min(size or _DATA_MAX, _DATA_MAX)])

    def _burst(self, reply: _Reply, content: bytes, offset: int) -> None:
        if offset >= len(content):
            reply.nak(_EOF)
            return
        while offset < len(content):
            chunk = content[offset : offset + _DATA_MAX]
            reply.offset = offset
            offset += len(chunk)
            reply.ack(chunk, burst_complete=offset >= len(content))

    def _list(self, reply: _Reply, raw_path: bytes, offset: int) -> None:
        path = raw_path.split(b"\x00", 1)[0].decode("utf-8", "replace").strip().strip("/")
        if path not in ("", "."):
            reply.nak(_NOT_FOUND)
            return
        files = sorted(p for p in self.folder.iterdir() if p.is_file())
        entries = [f"F{p.name}\t{p.stat().st_size}".encode() + b"\x00" for p in files]
        out = b""
        for entry in entries[offset:]:
            if len(out) + len(entry) > _DATA_MAX:
                break
            out += entry
        if not out:
            reply.nak(_EOF)
        else:
            reply.ack(out)


class _Reply:
    """The answer to one request (sequence number + 1, the request's opcode echoed)."""

    def __init__(
        self, server: FtpServer, m: Any, seq: int, session: int, opcode: int, offset: int
    ) -> None:
        self.server, self.m = server, m
        self.seq, self.session, self.opcode, self.offset = seq, session, opcode, offset

    def ack(self, data: bytes = b"", *, burst_complete: bool = False) -> None:
        self._send(_ACK, data, burst_complete)

    def nak(self, error: int) -> None:
        self._send(_NAK, bytes([error]), False)

    def _send(self, opcode: int, data: bytes, burst_complete: bool) -> None:
        self.seq = (self.seq + 1) & 0xFFFF
        head = _HEADER.pack(
            self.seq, self.session, opcode, len(data), self.opcode, int(burst_complete),
            self.offset,
        )  # fmt: skip
        payload = (head + data).ljust(251, b"\x00")
        m = self.m
        try:
            self.server.mav.file_transfer_protocol_send(
                0, m.get_srcSystem(), m.get_srcComponent(), list(payload)
            )
        except OSError as exc:  # the ground station's port is not open
            log.debug("SITL FTP reply not sent: %s", exc)
