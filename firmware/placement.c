/*
 * placement: the station's placement program. The station drives each robot to its place
 * with the camera in the loop, robot by robot, through addressed move messages from the OHC
 * (format in include/station_messages.h): turn left, turn right or go straight with this
 * robot's calibrated motor values for a number of ticks, then stop. The OHC repeats a
 * message until the next one, so a robot acts once per new sequence number.
 *
 * LED: a steady dim magenta while it waits (the placement program runs), cyan while it moves.
 */
#include <kilolib.h>

#include "station_messages.h"

#define COLOUR_IDLE RGB(1, 0, 1)
#define COLOUR_MOVING RGB(0, 2, 2)

static volatile uint8_t pending;       /* a new move waits in `move` */
static uint8_t move[6];                /* its data bytes */
static uint8_t acted, last_sequence;   /* a move has been acted on since start; its sequence */
static uint8_t moving;
static uint32_t motion_end;
static uint8_t applied_left, applied_right;

/* Set the motors, spinning up from rest at full power first (as kilolib advises). */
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

static void stop(void)
{
    drive(0, 0);
    moving = 0;
    set_color(COLOUR_IDLE);
}

/* Act on one new move addressed to this robot (a stop may be addressed to every robot). */
static void act(const uint8_t *d, uint8_t addressed)
{
    uint16_t ticks = (uint16_t)(d[4] | (d[5] << 8));
    uint8_t what = d[3];
    if (what == PLACE_STOP || !addressed || ticks == 0) {
        stop();
        return;
    }
    if (what == PLACE_FORWARD)
        drive(kilo_straight_left, kilo_straight_right);
    else if (what == PLACE_LEFT)
        drive(kilo_turn_left, 0);
    else if (what == PLACE_RIGHT)
        drive(0, kilo_turn_right);
    else {
        stop();
        return;
    }
    moving = 1;
    motion_end = kilo_ticks + ticks;
    set_color(COLOUR_MOVING);
}

static void message_rx(message_t *msg, distance_measurement_t *dist)
{
    (void)dist;
    if (msg->type != STATION_PLACEMENT_TYPE || pending)
        return;
    for (uint8_t k = 0; k < 6; k++)
        move[k] = msg->data[k];
    pending = 1;
}

static void setup(void)
{
    pending = 0;
    acted = 0;
    moving = 0;
    applied_left = applied_right = 0;
    set_motors(0, 0);
    set_color(COLOUR_IDLE);
}

static void loop(void)
{
    if (pending) {
        uint16_t uid = (uint16_t)(move[0] | (move[1] << 8));
        uint8_t mine = uid == kilo_uid;
        if ((mine || uid == STATION_EVERY_ROBOT) && (!acted || move[2] != last_sequence)) {
            last_sequence = move[2];
            acted = 1;
            act(move, mine);
        }
        pending = 0;
    }
    if (moving && kilo_ticks >= motion_end)
        stop();
}

int main(void)
{
    kilo_init();
    kilo_message_rx = message_rx;
    kilo_start(setup, loop);
    return 0;
}
