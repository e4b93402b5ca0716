/*
 * crc.c: kilolib's message_crc() on the host. Not part of the robot image (it is a pure
 * function), so its table is built once, when the library is loaded.
 */
#include "kilo_host.h"

static uint16_t crc_table[256];

/* CRC-16/MCRF4XX, one byte at a time: reflected polynomial 0x8408. */
__attribute__((constructor)) static void build_crc_table(void)
{
    for (int byte = 0; byte < 256; byte++) {
        uint16_t crc = (uint16_t)byte;
        for (int bit = 0; bit < 8; bit++)
            crc = (crc & 1) ? (uint16_t)((crc >> 1) ^ 0x8408) : (uint16_t)(crc >> 1);
        crc_table[byte] = crc;
    }
}

/* Over the 9 data bytes and the type; initial value 0xFFFF, no final XOR. */
uint16_t message_crc(const message_t *msg)
{
    uint16_t crc = 0xFFFF;
    const uint8_t *bytes = (const uint8_t *)msg;
    for (size_t k = 0; k < KH_MESSAGE_BYTES + 1; k++)
        crc = (uint16_t)((crc >> 8) ^ crc_table[(crc ^ bytes[k]) & 0xFF]);
    return crc;
}
