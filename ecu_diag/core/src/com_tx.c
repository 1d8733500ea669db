/* ECU Com's transmit side: ecu_diag/ecu.py's _status_frame, _candidates_frame, _health_1
 * and _health_2 over truckbus/packer.py's Packer, value for value. */
#include "com_tx.h"

/* Packer.encode's raw value: x held to [lo, hi], then (x - offset) / scale to nearest,
 * ties to even (rint in the default rounding mode, as Python's round); scale > 0 (the
 * generator admits no other), x a number (the callers check). */
static int64_t tx_raw(double x, double lo, double hi, double offset, double scale)
{
    const double held = x < lo ? lo : (x > hi ? hi : x);
    return (int64_t)rint((held - offset) / scale);
}

#include "com_ecu_table.h"      /* generated: the ECU's messages and their packer */

bool com_tx_test_status(int32_t message, const diag_outputs_t *out, uint8_t counter,
                        uint8_t data[8])
{
    double values[COM_TX_MAX_VALUES] = {0.0};
    bool has_test = false;
    for (int32_t k = 0; k < COM_TX_N_TESTS; k++) {
        const com_tx_test_t *t = &COM_TX_TESTS[k];
        if (t->message != message) {
            continue;
        }
        has_test = true;
        if (k < out->n_tests) {
            const diag_test_result_t *r = &out->tests[k];
            const double t_over_j = (double)r->T_over_J;
            if (isnan(t_over_j)) {
                return false;
            }
            values[t->valid] = r->valid ? 1.0 : 0.0;
            values[t->alarm] = r->alarm ? 1.0 : 0.0;
            values[t->t_over_j] = t_over_j;
        }
    }
    return has_test && com_tx_pack(message, values, counter, data);
}

bool com_tx_candidates(const diag_outputs_t *out, int32_t system, int64_t tick,
                       uint8_t counter, uint8_t data[8])
{
    double values[COM_TX_MAX_VALUES] = {0.0};
    values[COM_TX_V_ECU_CANDIDATES_SYSTEM] = (double)system;
    values[COM_TX_V_ECU_CANDIDATES_CANDIDATES] = (double)out->candidates;
    values[COM_TX_V_ECU_CANDIDATES_TICK] = (double)(tick % COM_TICK_MOD);
    values[COM_TX_V_ECU_CANDIDATES_ALARMED_TESTS] = (double)out->alarmed;
    return com_tx_pack(COM_TX_ECU_CANDIDATES, values, counter, data);
}

static double count16(uint32_t n)
{
    return (double)(n & 0xFFFFu);
}

bool com_tx_health(int32_t message, const com_t *com, uint8_t counter, uint8_t data[8])
{
    double values[COM_TX_MAX_VALUES] = {0.0};
    if (message == COM_TX_ECU_HEALTH_1) {
        values[COM_TX_V_ECU_HEALTH_1_BAD_CRC] = count16(com->refused[COM_BAD_CRC]);
        values[COM_TX_V_ECU_HEALTH_1_BAD_COUNTER] = count16(com->refused[COM_BAD_COUNTER]);
        values[COM_TX_V_ECU_HEALTH_1_BAD_DLC] = count16(com->refused[COM_BAD_DLC]);
    } else if (message == COM_TX_ECU_HEALTH_2) {
        values[COM_TX_V_ECU_HEALTH_2_UNKNOWN_ID] = count16(com->refused[COM_UNKNOWN_ID]);
        values[COM_TX_V_ECU_HEALTH_2_OUT_OF_RANGE] = count16(com->refused[COM_OUT_OF_RANGE]);
        values[COM_TX_V_ECU_HEALTH_2_TIMEOUTS] = count16(com->timeouts);
    } else {
        return false;
    }
    return com_tx_pack(message, values, counter, data);
}

const char *com_tx_message_name(int32_t k)
{
    return k >= 0 && k < COM_TX_N_MESSAGES ? COM_TX_NAMES[k] : NULL;
}
