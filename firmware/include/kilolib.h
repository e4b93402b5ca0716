/*
 * kilolib.h: the public API of kilolib, the Kilobot robot library, as this project uses it.
 *
 * Written from kilolib's documented API (kilobotics.com) and checked against kilolib's own
 * kilolib.h (the same names, types and callback signatures), for two purposes:
 *  - `make -C firmware check` compile-checks every program for the ATmega328P against it,
 *    without a kilolib checkout;
 *  - the host runtime (sim_backend/native) implements exactly these names, so a program
 *    builds unchanged for the robot and for the simulated world.
 * A real build (`make -C firmware KILOLIB=...`) uses the user's kilolib headers and library
 * instead, so programs use only names that kilolib itself declares.
 */
#ifndef KILOSTATION_KILOLIB_H
#define KILOSTATION_KILOLIB_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* LED colour: 2 bits per channel (0 off .. 3 full), red in the low bits. kilolib's own RGB has
 * no outer parentheses, so use RGB(...) only as a whole argument or initialiser, never as an
 * operand (with kilolib's, RGB(1, 0, 0) == c compares only the blue term with c). */
#define RGB(r, g, b) ((uint8_t)(((r) & 3) | (((g) & 3) << 2) | (((b) & 3) << 4)))
/* kilo_ticks per second (the hardware runs at about 30.5). */
#define TICKS_PER_SEC 31

/* Message types: user programs use 0..127; 0x80 and above are the OHC's system commands. */
typedef enum {
    NORMAL = 0,
    GPS,
    SPECIAL = 0x80,
    BOOT = 0x80,
    BOOTPGM_PAGE,
    BOOTPGM_SIZE,
    RESET,
    SLEEP,
    WAKEUP,
    CHARGE,
    VOLTAGE,
    RUN,
    READUID,
    CALIB
} message_type_t;

/* A message: 9 data bytes, the type, and the CRC-16 (see message_crc) over data and type. */
typedef struct __attribute__((__packed__)) {
    uint8_t data[9];
    uint8_t type;
    uint16_t crc;
} message_t;

/* The two 10-bit signal strengths measured while a message arrives. */
typedef struct {
    int16_t low_gain;
    int16_t high_gain;
} distance_measurement_t;

/* Callbacks: a message arrived (CRC checked); a message is wanted for sending (NULL: send
 * nothing this time); the last message went out without contention. */
typedef void (*message_rx_t)(message_t *msg, distance_measurement_t *dist);
typedef message_t *(*message_tx_t)(void);
typedef void (*message_tx_success_t)(void);

/* Clock: kilo_ticks counts from 0 at program start, about 31 per second. */
extern volatile uint32_t kilo_ticks;
/* Timer periods between transmission attempts (kilolib's default is about half a second). */
extern volatile uint16_t kilo_tx_period;
/* This robot's identity and calibrated motor duty cycles, loaded from EEPROM by kilo_init(). */
extern uint16_t kilo_uid;
extern uint8_t kilo_turn_left;
extern uint8_t kilo_turn_right;
extern uint8_t kilo_straight_left;
extern uint8_t kilo_straight_right;
/* kilolib.c also keeps the EEPROM's distance calibration tables (kilo_irhigh, kilo_irlow) as
 * globals, but kilolib.h does not declare them: programs use estimate_distance() instead. */

extern message_rx_t kilo_message_rx;
extern message_tx_t kilo_message_tx;
extern message_tx_success_t kilo_message_tx_success;

/* Set up the hardware and read the calibration; call first in main(). */
void kilo_init(void);
/* Run setup() once, then loop() over and over (never returns on the robot). */
void kilo_start(void (*setup)(void), void (*loop)(void));

/* Busy-wait ms milliseconds. */
void delay(uint16_t ms);
/* 10-bit sensor readings; -1 while a message is being received. */
int16_t get_ambientlight(void);
int16_t get_voltage(void);
int16_t get_temperature(void);
/* Motor duty cycles 0..255; keep at or below about 90 in normal use. */
void set_motors(uint8_t left, uint8_t right);
/* Both motors at full power for 15 ms, to start them from rest. */
void spinup_motors(void);
/* LED colour, best given with RGB(r, g, b). */
void set_color(uint8_t color);

/* Random bytes: from hardware noise (slow), and from a seeded software generator. */
uint8_t rand_hard(void);
uint8_t rand_soft(void);
void rand_seed(uint8_t seed);

/* Millimetres to the sender of a message from its distance measurement. */
uint8_t estimate_distance(const distance_measurement_t *dist);
/* The CRC a receiver checks: set msg->crc = message_crc(msg) before sending. */
uint16_t message_crc(const message_t *msg);

#ifdef __cplusplus
}
#endif

#endif /* KILOSTATION_KILOLIB_H */
