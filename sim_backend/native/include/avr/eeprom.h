/*
 * avr/eeprom.h on the host: avr-libc's EEPROM functions, against the running robot's own
 * 1 KiB EEPROM (kept by the runtime, readable from the simulator).
 */
#ifndef KILO_HOST_AVR_EEPROM_H
#define KILO_HOST_AVR_EEPROM_H

#include <stddef.h>
#include <stdint.h>

uint8_t kh_eeprom_read_byte(const uint8_t *address);
void kh_eeprom_write_byte(uint8_t *address, uint8_t value);
void kh_eeprom_read_block(void *destination, const void *source, size_t n);
void kh_eeprom_write_block(const void *source, void *destination, size_t n);

static inline uint8_t eeprom_read_byte(const uint8_t *address)
{
    return kh_eeprom_read_byte(address);
}

static inline void eeprom_write_byte(uint8_t *address, uint8_t value)
{
    kh_eeprom_write_byte(address, value);
}

static inline void eeprom_update_byte(uint8_t *address, uint8_t value)
{
    kh_eeprom_write_byte(address, value);
}

static inline uint16_t eeprom_read_word(const uint16_t *address)
{
    uint16_t value;
    kh_eeprom_read_block(&value, address, sizeof value);
    return value;
}

static inline void eeprom_write_word(uint16_t *address, uint16_t value)
{
    kh_eeprom_write_block(&value, address, sizeof value);
}

static inline void eeprom_update_word(uint16_t *address, uint16_t value)
{
    kh_eeprom_write_block(&value, address, sizeof value);
}

static inline void eeprom_read_block(void *destination, const void *source, size_t n)
{
    kh_eeprom_read_block(destination, source, n);
}

static inline void eeprom_write_block(const void *source, void *destination, size_t n)
{
    kh_eeprom_write_block(source, destination, n);
}

static inline void eeprom_update_block(const void *source, void *destination, size_t n)
{
    kh_eeprom_write_block(source, destination, n);
}

static inline int eeprom_is_ready(void)
{
    return 1;
}

#define eeprom_busy_wait() ((void)0)

#endif /* KILO_HOST_AVR_EEPROM_H */
