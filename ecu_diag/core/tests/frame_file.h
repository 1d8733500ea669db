/* The file of CAN frames the trace program reads (core_trace.c), as
 * ecu_diag/core/frames.py writes it:
 *
 *   FRAME_FILE_MAGIC (8 bytes), then one record of FRAME_RECORD_SIZE bytes per frame:
 *   bytes 0..3   the identifier, little endian (29 bits when extended)
 *   byte  4      the DLC: the number of data bytes, 0..8
 *   byte  5      FRAME_FLAG_* bits
 *   bytes 6..7   zero
 *   bytes 8..15  the data bytes, zero after the DLC's
 *
 * The frames are in the order they were received; a file holds at most
 * FRAME_FILE_MAX_RECORDS of them (an hour of the plant's 480 frames a second fits). */
#ifndef FRAME_FILE_H
#define FRAME_FILE_H

#define FRAME_FILE_MAGIC "CANFRM1\n"
#define FRAME_FILE_MAGIC_SIZE 8
#define FRAME_RECORD_SIZE 16
#define FRAME_RECORD_DATA 8
#define FRAME_FLAG_EXTENDED 0x01u
#define FRAME_FLAG_REMOTE 0x02u
#define FRAME_FILE_MAX_RECORDS 2000000L

#endif
