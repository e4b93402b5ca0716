/*
 * robot.c: kilolib's API on the host, for one robot at a time (see kilo_host.h).
 * Every global here is part of the robot image, so each robot has its own.
 */
#include <string.h>

#include "kilo_host.h"

#define TEMPERATURE_READING 300 /* the world models no temperature: a constant mid reading */
#define MS_PER_SECOND 1000

volatile uint32_t kilo_ticks;
volatile uint16_t kilo_tx_period = 3906;
uint16_t kilo_uid;
uint8_t kilo_turn_left, kilo_turn_right, kilo_straight_left, kilo_straight_right;
uint16_t kilo_irhigh[EEPROM_IR_TABLE_ENTRIES], kilo_irlow[EEPROM_IR_TABLE_ENTRIES];
message_rx_t kilo_message_rx;
message_tx_t kilo_message_tx;
message_tx_success_t kilo_message_tx_success;
kh_robot_t kh_robot;

static const uint8_t *robot_eeprom(void)
{
    return kh_io->eeprom + kh_index * EEPROM_SIZE;
}

/* A distance table entry: 16 bits, high byte first. */
static uint16_t read_u16_high_first(const uint8_t *at)
{
    return (uint16_t)((at[0] << 8) | at[1]);
}

void kilo_init(void)
{
    const uint8_t *e = robot_eeprom();
    kilo_ticks = 0;
    kilo_uid = (uint16_t)(e[EEPROM_UID] | (e[EEPROM_UID + 1] << 8));
    kilo_turn_left = e[EEPROM_TURN_LEFT];
    kilo_turn_right = e[EEPROM_TURN_RIGHT];
    kilo_straight_left = e[EEPROM_STRAIGHT_LEFT];
    kilo_straight_right = e[EEPROM_STRAIGHT_RIGHT];
    for (int k = 0; k < EEPROM_IR_TABLE_ENTRIES; k++) {
        kilo_irlow[k] = read_u16_high_first(e + EEPROM_IR_LOW_GAIN + 2 * k);
        kilo_irhigh[k] = read_u16_high_first(e + EEPROM_IR_HIGH_GAIN + 2 * k);
    }
}

void kilo_start(void (*setup)(void), void (*loop)(void))
{
    kh_robot.setup = setup;
    kh_robot.loop = loop;
}

/* Time passes in whole ticks: the robot's clock moves on and loop() waits for the world.
 * A delay shorter than a tick (such as a 15 ms spin-up) takes no simulated time. */
void delay(uint16_t ms)
{
    uint32_t ticks = (uint32_t)ms * TICKS_PER_SEC / MS_PER_SECOND;
    if (!ticks)
        return;
    kilo_ticks += ticks;
    kh_robot.resume_tick = (int64_t)kilo_ticks + 1;
}

int16_t get_ambientlight(void)
{
    if (kh_lighting && kh_io->x) {
        double offset = kh_io->sensor_offset ? *kh_io->sensor_offset : 0.0;
        double x = kh_io->x[kh_index] + offset * kh_io->cos_theta[kh_index];
        double y = kh_io->y[kh_index] + offset * kh_io->sin_theta[kh_index];
        return kh_lighting(x, y);
    }
    return kh_io->light[kh_index];
}

int16_t get_voltage(void)
{
    return (int16_t)kh_io->voltage;
}

int16_t get_temperature(void)
{
    return TEMPERATURE_READING;
}

void set_motors(uint8_t left, uint8_t right)
{
    kh_robot.motor_left = left;
    kh_robot.motor_right = right;
}

void spinup_motors(void)
{
    set_motors(255, 255);
    delay(15);
}

void set_color(uint8_t color)
{
    kh_robot.colour = color;
}

/* splitmix64: the robot's hardware-noise stream, seeded per robot from the world's seed. */
uint8_t rand_hard(void)
{
    uint64_t z = (kh_robot.hard_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return (uint8_t)((z ^ (z >> 31)) >> 56);
}

/* A 32-bit linear congruential generator; its high byte is the output. */
uint8_t rand_soft(void)
{
    kh_robot.soft_state = kh_robot.soft_state * 1664525u + 1013904223u;
    return (uint8_t)(kh_robot.soft_state >> 24);
}

void rand_seed(uint8_t seed)
{
    kh_robot.soft_state = 0x9E3779B9u ^ seed;
}

/* The world delivers the distance estimate itself, in both readings (see controller.py). */
uint8_t estimate_distance(const distance_measurement_t *dist)
{
    int16_t mm = dist->high_gain;
    return (uint8_t)(mm < 0 ? 0 : mm > 255 ? 255 : mm);
}
