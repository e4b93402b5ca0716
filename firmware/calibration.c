/*
 * calibration: the station's calibration program. It takes addressed user messages from the
 * OHC (format in include/station_messages.h) and writes this robot's motor values, uid and
 * distance tables to the EEPROM addresses kilolib reads at start (include/eeprom_map.h), and
 * runs motion checks with its calibrated values or with given ones.
 *
 * LED: blue idle, yellow moving, green for a second after a write, red for a second after a
 * message it refused (a bad table index, a broadcast write). The new uid and motor values
 * apply at once; new distance tables when kilolib next starts (kilo_init reads them).
 */
#include <avr/eeprom.h>
#include <kilolib.h>

#include "eeprom_map.h"
#include "station_messages.h"

#define FEEDBACK_TICKS TICKS_PER_SEC
#define COLOUR_IDLE RGB(0, 0, 1)
#define COLOUR_MOVING RGB(2, 2, 0)
#define COLOUR_WRITTEN RGB(0, 2, 0)
#define COLOUR_REFUSED RGB(2, 0, 0)

static volatile uint8_t pending;       /* a new command waits in `command` */
static uint8_t command[9];             /* its data bytes */
static uint8_t last_command, last_sequence;
static uint8_t acted;                  /* a command has been acted on since start */
static uint8_t moving;
static uint32_t motion_end;
static uint32_t feedback_end;
static uint8_t applied_left, applied_right;

static void drive(uint8_t left, uint8_t right)
{
    uint8_t start_left = left && !applied_left, start_right = right && !applied_right;
    if (start_left || start_right) {
        set_motors(start_left ? 255 : left, start_right ? 255 : right);
        delay(15);
    }
    set_motors(left, right);
    applied_left = left;
    applied_right = right;
}

static void feedback(uint8_t colour)
{
    set_color(colour);
    feedback_end = kilo_ticks + FEEDBACK_TICKS;
}

static void write_table(uint16_t base, const uint8_t *args)
{
    uint8_t start = args[0];
    for (uint8_t k = 0; k < 4; k++)
        eeprom_update_byte((uint8_t *)(base + 2 * start + k), args[1 + k]);
}

static void start_motion(uint8_t left, uint8_t right, const uint8_t *duration)
{
    drive(left, right);
    moving = 1;
    motion_end = kilo_ticks + (uint16_t)(duration[0] | (duration[1] << 8));
    set_color(COLOUR_MOVING);
}

/* Act on one command addressed to this robot (or to every robot). */
static void act(const uint8_t *d, uint8_t addressed)
{
    const uint8_t *args = d + 4;
    uint8_t what = d[2];
    if (!addressed && (what == CAL_MOTORS || what == CAL_UID || what == CAL_IR_LOW ||
                       what == CAL_IR_HIGH)) {
        feedback(COLOUR_REFUSED);
        return;
    }
    switch (what) {
    case CAL_MOTORS:
        eeprom_update_byte((uint8_t *)EEPROM_TURN_LEFT, args[0]);
        eeprom_update_byte((uint8_t *)EEPROM_TURN_RIGHT, args[1]);
        eeprom_update_byte((uint8_t *)EEPROM_STRAIGHT_LEFT, args[2]);
        eeprom_update_byte((uint8_t *)EEPROM_STRAIGHT_RIGHT, args[3]);
        kilo_turn_left = args[0];
        kilo_turn_right = args[1];
        kilo_straight_left = args[2];
        kilo_straight_right = args[3];
        feedback(COLOUR_WRITTEN);
        break;
    case CAL_UID:
        eeprom_update_byte((uint8_t *)EEPROM_UID, args[0]);
        eeprom_update_byte((uint8_t *)(EEPROM_UID + 1), args[1]);
        kilo_uid = (uint16_t)(args[0] | (args[1] << 8));
        feedback(COLOUR_WRITTEN);
        break;
    case CAL_IR_LOW:
    case CAL_IR_HIGH:
        if (args[0] > CAL_IR_LAST_START) {
            feedback(COLOUR_REFUSED);
            break;
        }
        write_table(what == CAL_IR_LOW ? EEPROM_IR_LOW_GAIN : EEPROM_IR_HIGH_GAIN, args);
        feedback(COLOUR_WRITTEN);
        break;
    case CAL_MOTION_CHECK:
        if (args[0] == CAL_FORWARD)
            start_motion(kilo_straight_left, kilo_straight_right, args + 1);
        else if (args[0] == CAL_LEFT)
            start_motion(kilo_turn_left, 0, args + 1);
        else if (args[0] == CAL_RIGHT)
            start_motion(0, kilo_turn_right, args + 1);
        else
            feedback(COLOUR_REFUSED);
        break;
    case CAL_DRIVE:
        start_motion(args[0], args[1], args + 2);
        break;
    case CAL_STOP:
        drive(0, 0);
        moving = 0;
        set_color(COLOUR_IDLE);
        break;
    default:
        feedback(COLOUR_REFUSED);
    }
}

static void message_rx(message_t *msg, distance_measurement_t *dist)
{
    (void)dist;
    if (msg->type != STATION_CALIBRATION_TYPE || pending)
        return;
    for (uint8_t k = 0; k < 9; k++)
        command[k] = msg->data[k];
    pending = 1;
}

static void setup(void)
{
    pending = 0;
    acted = 0;
    moving = 0;
    feedback_end = 0;
    applied_left = applied_right = 0;
    set_motors(0, 0);
    set_color(COLOUR_IDLE);
}

static void loop(void)
{
    if (pending) {
        uint16_t uid = (uint16_t)(command[0] | (command[1] << 8));
        uint8_t fresh = !acted || command[2] != last_command || command[3] != last_sequence;
        if (fresh && (uid == kilo_uid || uid == STATION_EVERY_ROBOT)) {
            last_command = command[2];
            last_sequence = command[3];
            acted = 1;
            act(command, uid == kilo_uid);
        }
        pending = 0;
    }
    if (moving && kilo_ticks >= motion_end) {
        drive(0, 0);
        moving = 0;
        set_color(COLOUR_IDLE);
    }
    if (feedback_end && kilo_ticks >= feedback_end) {
        feedback_end = 0;
        set_color(moving ? COLOUR_MOVING : COLOUR_IDLE);
    }
}

int main(void)
{
    kilo_init();
    kilo_message_rx = message_rx;
    kilo_start(setup, loop);
    return 0;
}
