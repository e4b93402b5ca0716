/*
 * eeprom_map.h: where kilolib keeps a robot's calibration in the ATmega328P's EEPROM.
 *
 * kilo_init() reads these at every start: the motor duty cycles, the uid (16 bits, low byte
 * first) and the two distance tables (EEPROM_IR_TABLE_ENTRIES entries of 16 bits each, high
 * byte first). The station's calibration program writes them; the host runtime
 * (sim_backend/native) reads them. The Python twin is ohc_protocol/kilolib.py, tested equal.
 */
#ifndef KILOSTATION_EEPROM_MAP_H
#define KILOSTATION_EEPROM_MAP_H

#define EEPROM_SIZE 1024 /* bytes */
#define EEPROM_ERASED 0xFF /* what an unwritten byte reads */
#define EEPROM_OSCCAL 0x01
#define EEPROM_TURN_LEFT 0x05
#define EEPROM_TURN_RIGHT 0x09
#define EEPROM_STRAIGHT_LEFT 0x0C
#define EEPROM_STRAIGHT_RIGHT 0x14
#define EEPROM_IR_LOW_GAIN 0x20
#define EEPROM_IR_HIGH_GAIN 0x50
#define EEPROM_IR_TABLE_ENTRIES 14
#define EEPROM_TX_MASK 0x90
#define EEPROM_UID 0xB0

#endif /* KILOSTATION_EEPROM_MAP_H */
