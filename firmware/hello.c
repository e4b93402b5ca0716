/*
 * hello: a minimal kilolib program. It says its uid twice a second and alternates every two
 * seconds between driving straight (LED green) and turning left (LED blue).
 */
#include <kilolib.h>

static message_t msg;
static uint32_t next_change;
static uint8_t straight;

static message_t *message_tx(void)
{
    return &msg;
}

static void setup(void)
{
    msg.type = NORMAL;
    msg.data[0] = (uint8_t)(kilo_uid & 0xFF);
    msg.data[1] = (uint8_t)(kilo_uid >> 8);
    msg.crc = message_crc(&msg);
    next_change = kilo_ticks;
    straight = 0;
}

static void loop(void)
{
    if (kilo_ticks < next_change)
        return;
    straight = !straight;
    spinup_motors();
    if (straight) {
        set_motors(kilo_straight_left, kilo_straight_right);
        set_color(RGB(0, 1, 0));
    } else {
        set_motors(kilo_turn_left, 0);
        set_color(RGB(0, 0, 1));
    }
    next_change = kilo_ticks + 2 * TICKS_PER_SEC;
}

int main(void)
{
    kilo_init();
    kilo_message_tx = message_tx;
    kilo_start(setup, loop);
    return 0;
}
