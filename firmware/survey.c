/*
 * survey: the station's survey program, for measuring who hears whom and how strongly.
 * Every robot broadcasts its uid and a counter of its messages sent (type
 * STATION_SURVEY_TYPE) about twice a second, and moves in place: it pivots about its left leg
 * for 1..4 s, pauses 0.5..2 s, and again, so its distance to its neighbours keeps changing
 * while it stays in range. A robot in listener mode stands still, stops broadcasting and
 * prints one line per message it hears on its debug serial port (38400 8N1):
 * "survey <uid> <counter> <low_gain> <high_gain> <tick>\n", and "survey-mode <0|1> <tick>\n"
 * when its mode changes (ohc_protocol/survey_program.py reads them). The station switches
 * modes with an addressed control message (include/station_messages.h). LED: green
 * broadcasting, cyan listening.
 */
#include <kilolib.h>

#include "debug_serial.h"
#ifdef __AVR__
#include <util/atomic.h>
#define SURVEY_ATOMIC ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
#else
#define SURVEY_ATOMIC
#endif
#include "station_messages.h"

#define HEARD_SLOTS 8

typedef struct {
    uint16_t uid;
    uint16_t counter;
    int16_t low_gain;
    int16_t high_gain;
    uint32_t tick;
} heard_t;

static message_t out;
static uint16_t counter;
static uint8_t listening;
static volatile uint8_t wanted_mode, mode_changed;
/* Messages heard since the last loop (message_rx runs in an interrupt on the robot). */
static heard_t heard[HEARD_SLOTS];
static volatile uint8_t heard_count, heard_dropped;
static uint8_t pivoting;
static uint32_t spell_end;

static void update_message(void)
{
    out.type = STATION_SURVEY_TYPE;
    out.data[0] = (uint8_t)(kilo_uid & 0xFF);
    out.data[1] = (uint8_t)(kilo_uid >> 8);
    out.data[2] = (uint8_t)(counter & 0xFF);
    out.data[3] = (uint8_t)(counter >> 8);
    for (uint8_t k = 4; k < 9; k++)
        out.data[k] = 0;
    out.crc = message_crc(&out);
}

static message_t *message_tx(void)
{
    return listening ? 0 : &out;
}

static void message_tx_success(void)
{
    counter++;
    update_message();
}

static void message_rx(message_t *msg, distance_measurement_t *dist)
{
    if (msg->type == STATION_SURVEY_CONTROL_TYPE) {
        uint16_t uid = (uint16_t)(msg->data[0] | (msg->data[1] << 8));
        if (uid == kilo_uid || uid == STATION_EVERY_ROBOT) {
            wanted_mode = msg->data[2] == SURVEY_LISTEN;
            mode_changed = 1;
        }
        return;
    }
    if (msg->type != STATION_SURVEY_TYPE || !listening)
        return;
    if (heard_count >= HEARD_SLOTS) {
        if (heard_dropped < 255)
            heard_dropped++;
        return;
    }
    heard_t *h = &heard[heard_count];
    h->uid = (uint16_t)(msg->data[0] | (msg->data[1] << 8));
    h->counter = (uint16_t)(msg->data[2] | (msg->data[3] << 8));
    h->tick = kilo_ticks;
    h->low_gain = dist->low_gain;
    h->high_gain = dist->high_gain;
    heard_count++;
}

static void setup(void)
{
    debug_serial_init();
    counter = 0;
    listening = 0;
    mode_changed = 0;
    heard_count = heard_dropped = 0;
    update_message();
    pivoting = 0;
    spell_end = kilo_ticks + 15 + rand_soft() % 48;
    set_motors(0, 0);
    set_color(RGB(0, 1, 0));
}

/* Senders pivot about the left leg for 1..4 s, pause 0.5..2 s, and again; a listener stands. */
static void move_in_place(void)
{
    if (listening) {
        if (pivoting)
            set_motors(0, 0);
        pivoting = 0;
        return;
    }
    if (kilo_ticks < spell_end)
        return;
    pivoting = !pivoting;
    if (pivoting) {
        spell_end = kilo_ticks + TICKS_PER_SEC + rand_soft() % 94;
        set_motors(255, 0); /* the spin-up kilolib's motion checks use */
        delay(15);
        set_motors(kilo_turn_left, 0);
    } else {
        spell_end = kilo_ticks + 15 + rand_soft() % 48;
        set_motors(0, 0);
    }
}

static void loop(void)
{
    if (mode_changed) {
        mode_changed = 0;
        if (listening != wanted_mode) {
            listening = wanted_mode;
            printf("survey-mode %u %lu\n", listening, (unsigned long)kilo_ticks);
        }
        heard_count = 0;
        set_color(listening ? RGB(0, 1, 1) : RGB(0, 1, 0));
    }
    move_in_place();
    heard_t batch[HEARD_SLOTS];
    uint8_t count, dropped;
    SURVEY_ATOMIC
    {
        count = heard_count;
        dropped = heard_dropped;
        for (uint8_t k = 0; k < count; k++)
            batch[k] = heard[k];
        heard_count = 0;
        heard_dropped = 0;
    }
    for (uint8_t k = 0; k < count; k++)
        printf("survey %u %u %d %d %lu\n", batch[k].uid, batch[k].counter, batch[k].low_gain,
               batch[k].high_gain, (unsigned long)batch[k].tick);
    if (dropped)
        printf("survey-dropped %u\n", dropped);
}

int main(void)
{
    kilo_init();
    kilo_message_rx = message_rx;
    kilo_message_tx = message_tx;
    kilo_message_tx_success = message_tx_success;
    kilo_start(setup, loop);
    return 0;
}
