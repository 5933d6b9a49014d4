// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.
// Equals binascii.crc_hqx(data, 0xFFFF) on the host and avr-libc
// _crc_xmodem_update seeded with 0xFFFF on the board.
#ifndef LABKIT_CRC16_H
#define LABKIT_CRC16_H

#include <stddef.h>
#include <stdint.h>

namespace labkit {

uint16_t crc16_update(uint16_t crc, uint8_t byte);
uint16_t crc16(const uint8_t* data, size_t len, uint16_t crc = 0xFFFF);

}  // namespace labkit

#endif
