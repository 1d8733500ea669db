/* End-to-end protection of periodic frames, as truckbus/e2e.py: a 4-bit alive counter and
 * CRC-8 SAE J1850 (AUTOSAR Crc_CalculateCRC8, E2E Profile 1): polynomial 0x1D, initial
 * value 0xFF, final XOR 0xFF; check value 0x4B for "123456789". */
#ifndef E2E_H
#define E2E_H

#include <stddef.h>
#include <stdint.h>

/* CRC-8 SAE J1850 of the n bytes at data (n: a frame's length, 8; 64 on CAN FD). */
uint8_t e2e_crc8_sae_j1850(const uint8_t *data, size_t n);

/* The CRC of a frame's dlc bytes other than the CRC's own byte crc_index, in order
 * (crc_index >= dlc: all dlc bytes, as the Python's slices). */
uint8_t e2e_frame_crc(const uint8_t *data, size_t dlc, size_t crc_index);

/* The alive counter after counter, modulo 16; range 0..15. */
uint8_t e2e_next_counter(uint8_t counter);

#endif
