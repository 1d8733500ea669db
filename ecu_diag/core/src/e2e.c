/* End-to-end protection: truckbus/e2e.py function for function. */
#include "e2e.h"

#include "e2e_crc8_table.h"     /* generated: truckbus.e2e's table of the polynomial 0x1D */

uint8_t e2e_crc8_sae_j1850(const uint8_t *data, size_t n)
{
    uint8_t crc = 0xFFu;
    for (size_t i = 0u; i < n; i++) {
        crc = E2E_CRC8_TABLE[crc ^ data[i]];
    }
    return (uint8_t)(crc ^ 0xFFu);
}

uint8_t e2e_frame_crc(const uint8_t *data, size_t dlc, size_t crc_index)
{
    /* data[:crc_index] + data[crc_index + 1:], without the copy */
    uint8_t crc = 0xFFu;
    for (size_t i = 0u; i < dlc; i++) {
        if (i != crc_index) {
            crc = E2E_CRC8_TABLE[crc ^ data[i]];
        }
    }
    return (uint8_t)(crc ^ 0xFFu);
}

uint8_t e2e_next_counter(uint8_t counter)
{
    return (uint8_t)((counter + 1u) & 0x0Fu);
}
