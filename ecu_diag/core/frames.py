"""Files of CAN frames for the C core's trace program (``core_trace``, built by
``make firmware``), in the format ``ecu_diag/core/tests/frame_file.h`` defines:

    MAGIC (8 bytes), then one 16-byte record per frame: the identifier (uint32, little
    endian), the DLC, the flags (bit 0 extended identifier, bit 1 remote frame, bit 2 error
    frame), two zero bytes and the 8 data bytes (zero after the DLC's)

    python -m ecu_diag.core.frames RUN.log FRAMES     # a candump -L log, as replay reads it

``write_frames`` takes python-can messages, from ``ecu_diag.replay.read_log`` or a
plant's ``Publisher``, in the order they were received. The records are those the C
core's Com takes in bursts (``com_receive_records``, include/com.h), where ``received``
writes any frame's, longer ones included.
"""

from __future__ import annotations

import argparse
import struct
import sys
from collections.abc import Iterable
from pathlib import Path

import can

MAGIC = b"CANFRM1\n"
RECORD = struct.Struct("<IBBxx8s")
FLAG_EXTENDED = 0x01
FLAG_REMOTE = 0x02
FLAG_ERROR = 0x04
MAX_RECORDS = 2_000_000


class FrameFileError(ValueError):
    """A frame the format cannot hold, or a file not of the format; the message says which."""


def record(frame: can.Message) -> bytes:
    """The 16 bytes of one frame."""
    data = bytes(frame.data)
    if frame.dlc > 8 or len(data) > 8:
        raise FrameFileError(f"frame {frame.arbitration_id:#x}: {max(frame.dlc, len(data))} "
                             f"data bytes, the format holds classic CAN frames of at most 8")
    dlc = frame.dlc if frame.is_remote_frame else len(data)
    return RECORD.pack(frame.arbitration_id, dlc, _flags(frame), data)


def _flags(frame: can.Message) -> int:
    return ((FLAG_EXTENDED if frame.is_extended_id else 0)
            | (FLAG_REMOTE if frame.is_remote_frame else 0)
            | (FLAG_ERROR if frame.is_error_frame else 0))


def received(frame: can.Message, _pack=RECORD.pack) -> bytes:
    """The record of any received frame for Com: the number of its data bytes (up to 255;
    more than 8 for a CAN FD frame, which Com refuses on its DLC) and its first 8."""
    data = frame.data
    return _pack(frame.arbitration_id, min(len(data), 255), _flags(frame), bytes(data[:8]))


def write_frames(path: Path, frames: Iterable[can.Message]) -> int:
    """Write the frames to ``path``; return how many."""
    n = 0
    try:
        with Path(path).open("wb") as f:
            f.write(MAGIC)
            for frame in frames:
                if n == MAX_RECORDS:
                    raise FrameFileError(f"{path}: more than {MAX_RECORDS} frames")
                f.write(record(frame))
                n += 1
    except BaseException:
        Path(path).unlink(missing_ok=True)       # no half-written file
        raise
    return n


def read_frames(path: Path) -> list[can.Message]:
    """The frames of a file ``write_frames`` wrote (timestamps are not kept)."""
    raw = Path(path).read_bytes()
    if not raw.startswith(MAGIC) or (len(raw) - len(MAGIC)) % RECORD.size:
        raise FrameFileError(f"{path}: not a frame file")
    out = []
    for ident, dlc, flags, data in RECORD.iter_unpack(raw[len(MAGIC):]):
        remote = bool(flags & FLAG_REMOTE)
        out.append(can.Message(arbitration_id=ident, is_extended_id=bool(flags & FLAG_EXTENDED),
                               is_remote_frame=remote, is_error_frame=bool(flags & FLAG_ERROR),
                               dlc=dlc, data=b"" if remote else data[:dlc]))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ecu_diag.core.frames",
                                     description="A candump -L log's frames as a frame file "
                                     "for the C core's trace program.")
    parser.add_argument("log", type=Path, help="candump -L log (plant-sim run --log)")
    parser.add_argument("out", type=Path, help="frame file to write")
    args = parser.parse_args(argv)
    from ecu_diag.replay import LogError, read_log
    try:
        n = write_frames(args.out, read_log(args.log))
    except (LogError, FrameFileError) as exc:
        print(exc, file=sys.stderr)
        return 1
    print(f"{args.out}: {n} frames")
    return 0


if __name__ == "__main__":
    sys.exit(main())
