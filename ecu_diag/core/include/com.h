/* ECU Com: received frames to ticks of checked signals, as ecu_diag/com.py's Com over
 * truckbus/codec.py's Checker, tick for tick.
 *
 * Each frame is checked in the Python's order: identifier (a plant message, extended, not
 * remote or error), DLC, CRC-8, alive counter (the next of its message's last), signal
 * ranges; a refused frame is counted by kind and goes no further. Frames of one tick share
 * its alive counter; the first carries the tick number (20 bits on the bus, unwrapped). A
 * tick is handed on when all its frames are in or when the next tick starts. A message not
 * received for more than timeout_ticks ticks is timed out, and its counter sequence
 * restarts with its next frame; a gap of more than timeout_ticks whole ticks is an outage.
 *
 * The plant's messages, their order and the order of a tick's values are generated from
 * the DBC (com_plant.h). Frames are unpacked by cantools' codec (truck.c) and each value
 * is raw * scale + offset in real_t, as the codec's decode computes it: the double build's
 * values are the Python's bit for bit, the float build's within a few float roundings
 * (no double arithmetic on the target). Ranges are checked on the raw integers, between
 * the raw values the Python's decode takes within the DBC's limits, so both builds refuse
 * exactly what the Python refuses.
 *
 * Counters (refusals, timeouts, outages, ticks) count modulo 2^32. Tick numbers are int64
 * and >= 0: one tick handed on moves the number by less than COM_TICK_MOD (the generator
 * admits tick signals of at most 20 bits), so 2^42 ticks (1700 years at 80 Hz) stay below
 * 2^62. */
#ifndef COM_H
#define COM_H

#include "com_plant.h"
#include "core_types.h"

#define COM_TICK_MOD 1048576                /* 2^20: ecu_diag.com.TICK_MOD */

/* Kinds of refused frames, in truckbus.codec.REFUSALS' order */
typedef enum {
    COM_UNKNOWN_ID = 0,
    COM_BAD_DLC,
    COM_BAD_CRC,
    COM_BAD_COUNTER,
    COM_OUT_OF_RANGE,
    COM_N_REFUSALS
} com_refusal_t;

/* One tick handed on (ecu_diag.com.Tick). Bit k of fresh and timed_out: message k of
 * com_plant.h (COM_MSG_...). */
typedef struct {
    int64_t tick;                           /* the plant's tick, >= 0 */
    real_t values[COM_N_VALUES];            /* the latest accepted value of every signal */
    uint32_t fresh;                         /* messages received in this tick */
    uint32_t timed_out;                     /* messages older than the timeout */
    bool has_outage_from;                   /* after a gap of more than timeout_ticks ticks: */
    int64_t outage_from;                    /* the tick at which every message timed out */
} com_tick_t;

/* The state, owned by the caller (static in the application); com_init sets every member. */
typedef struct {
    int32_t timeout_ticks;                  /* the calibration's [com] timeout_ticks */
    uint32_t refused[COM_N_REFUSALS];
    uint32_t timeouts;                      /* a message newly timed out */
    uint32_t outages;
    uint32_t ticks;                         /* ticks handed on */
    real_t values[COM_N_VALUES];            /* 0 until received (never used: timed out) */
    /* the checker: each message's last alive counter (0..15), kept even when its frame is
     * refused for the counter or a range, forgotten when the message times out */
    bool has_counter_of[COM_N_MESSAGES];
    uint8_t counter_of[COM_N_MESSAGES];
    /* the tick each message was last received in, forgotten when the plant restarts */
    bool has_last_seen[COM_N_MESSAGES];
    int64_t last_seen[COM_N_MESSAGES];
    uint32_t timed_out;                     /* of the last tick handed on */
    /* the tick being assembled: its alive counter, messages in, their values, tick number */
    bool assembling;
    uint8_t counter;
    uint32_t frames;
    real_t pending[COM_N_VALUES];
    bool has_raw_tick;
    int64_t raw_tick;                       /* 0 .. COM_TICK_MOD - 1, as decoded */
    /* the last tick handed on */
    bool has_last_tick;
    int64_t last_tick;
    uint8_t last_counter;
} com_t;

/* A Com that has seen nothing: Com(db, timeout_ticks). */
void com_init(com_t *com, int32_t timeout_ticks);

/* Com.receive: take one frame (id, extended or standard, remote or error, its dlc bytes at
 * data) and write the ticks it completes to out; returns how many (0, 1 or 2). Frames of
 * the messages other nodes send (the ECU's), with extended ids, are ignored uncounted. */
int32_t com_receive(com_t *com, uint32_t id, bool extended, bool remote_or_error,
                    const uint8_t *data, uint8_t dlc, com_tick_t out[2]);

/* A received frame as com_receive_records takes it (ecu_diag/core/frames.py's RECORD, the
 * records of tests/frame_file.h's files), 16 bytes: bytes 0..3 the identifier, little
 * endian; byte 4 the number of data bytes (more than 8 for a longer frame, whose first 8
 * alone are held); byte 5 COM_RECORD_* flags; bytes 6..7 zero; bytes 8..15 the data bytes,
 * zero after the frame's. */
#define COM_RECORD_SIZE 16
#define COM_RECORD_DATA 8
#define COM_RECORD_EXTENDED 0x01u
#define COM_RECORD_REMOTE 0x02u
#define COM_RECORD_ERROR 0x04u

/* com_receive of each of n records in turn: a burst of frames, as a CAN driver's receive
 * FIFO hands them on. Writes the ticks they complete to out, in order, and returns how
 * many (at most 2 n: out has room for 2 n). */
int32_t com_receive_records(com_t *com, const uint8_t *records, int32_t n, com_tick_t *out);

/* Com.flush: hand on a tick still being assembled (at the end of a run); returns 0 or 1. */
int32_t com_flush(com_t *com, com_tick_t *out);

/* The name of value i of a tick, of message k (bit k), of refusal kind r (REFUSALS'
 * spelling); NULL out of range. */
const char *com_value_name(int32_t i);
const char *com_message_name(int32_t k);
const char *com_refusal_name(int32_t r);

#endif
