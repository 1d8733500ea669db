/* The file of CAN frames the trace programs read (core_trace.c, core_ecu.c), as
 * ecu_diag/core/frames.py writes it:
 *
 *   FRAME_FILE_MAGIC (8 bytes), then one record per frame: the records com_receive_records
 *   takes (include/com.h's COM_RECORD_*), of frames of at most 8 data bytes
 *
 * The frames are in the order they were received; a file holds at most
 * FRAME_FILE_MAX_RECORDS of them (an hour of the plant's 480 frames a second fits). */
#ifndef FRAME_FILE_H
#define FRAME_FILE_H

#include "com.h"

#define FRAME_FILE_MAGIC "CANFRM1\n"
#define FRAME_FILE_MAGIC_SIZE 8
#define FRAME_RECORD_SIZE COM_RECORD_SIZE
#define FRAME_RECORD_DATA COM_RECORD_DATA
#define FRAME_FLAG_EXTENDED COM_RECORD_EXTENDED
#define FRAME_FLAG_REMOTE COM_RECORD_REMOTE
#define FRAME_FILE_MAX_RECORDS 2000000L

#endif
