/* A board test program (not kilolib): writes two EEPROM bytes (0xA5 at 0x200, its uid's low
 * byte plus one at 0x201) and keeps PIND0 (low while charging) in GPIOR0. */
#include <avr/eeprom.h>
#include <avr/io.h>
#include <stdint.h>
#include "eeprom_map.h"

int main(void) {
    uint8_t uid = eeprom_read_byte((const uint8_t *)EEPROM_UID);
    eeprom_write_byte((uint8_t *)0x200, 0xA5);
    eeprom_write_byte((uint8_t *)0x201, (uint8_t)(uid + 1));
    for (;;) GPIOR0 = PIND & 1;
}
