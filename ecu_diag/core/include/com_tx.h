/* ECU Com's transmit side: the frames of the ECU's own messages, packed as
 * truckbus/packer.py packs them for ecu_diag/ecu.py, byte for byte.
 *
 * Each value is held to its sender's range (the DBC's [minimum, maximum] within what its
 * raw bits carry), then (value - offset) / scale is rounded to nearest, ties to even, and
 * packed by cantools' codec (truck.c); the CRC-8 goes over the other bytes. The packing
 * works in double, as the codec's _encode functions and the Python do, in both builds:
 * the same outputs give the same frame. The messages and where their values are:
 * com_ecu.h, generated from the DBC. A value that is not a number packs no frame (the
 * Python refuses it too). */
#ifndef COM_TX_H
#define COM_TX_H

#include "com.h"
#include "com_ecu.h"
#include "core_types.h"
#include "diagnosis.h"

/* The frame of a status message (COM_TX_ECU_TEST_STATUS_...) with its tests' valid,
 * alarm and T_over_J from out (a test beyond out->n_tests: 0, 0, 0). False when message
 * carries no test, or a T/J is not a number. */
bool com_tx_test_status(int32_t message, const diag_outputs_t *out, uint8_t counter,
                        uint8_t data[8]);

/* ECU_CANDIDATES: the system (1..3), out's candidates and alarmed tests, the tick modulo
 * COM_TICK_MOD (tick >= 0). */
bool com_tx_candidates(const diag_outputs_t *out, int32_t system, int64_t tick,
                       uint8_t counter, uint8_t data[8]);

/* ECU_HEALTH_1 (bad CRC, bad counter, bad DLC) or ECU_HEALTH_2 (unknown ids, out of
 * range, timeouts): com's counts modulo 65536. False for another message. */
bool com_tx_health(int32_t message, const com_t *com, uint8_t counter, uint8_t data[8]);

/* The name of ECU message k (COM_TX_...), NULL out of range. */
const char *com_tx_message_name(int32_t k);

#endif
