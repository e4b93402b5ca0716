/*
 * eeprom_map.h: where kilolib keeps a robot's calibration in the ATmega328P's EEPROM.
 *
 * kilo_init() reads these at every start: the motor duty cycles, the uid and the two
 * distance tables (14 entries of 16 bits each, high byte first).
 */
#ifndef KILOSTATION_EEPROM_MAP_H
#define KILOSTATION_EEPROM_MAP_H

#define EEPROM_OSCCAL 0x01
#define EEPROM_TURN_LEFT 0x05
#define EEPROM_TURN_RIGHT 0x09
#define EEPROM_STRAIGHT_LEFT 0x0C
#define EEPROM_STRAIGHT_RIGHT 0x14
#define EEPROM_IRLOW 0x20
#define EEPROM_IRHIGH 0x50
#define EEPROM_IR_ENTRIES 14
#define EEPROM_TXMASK 0x90
#define EEPROM_UID 0xB0

#endif /* KILOSTATION_EEPROM_MAP_H */
