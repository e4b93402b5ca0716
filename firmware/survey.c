/*
 * survey: the station's survey program, for measuring who hears whom and how strongly.
 * Every robot broadcasts its uid and a counter (type STATION_SURVEY_TYPE) about twice a
 * second. A robot in listener mode stops broadcasting and prints one line per message it
 * hears on its debug serial port (38400 8N1): "survey <uid> <low_gain> <high_gain>\n", the
 * sender's uid and the raw distance readings. The station switches modes with an addressed
 * control message (include/station_messages.h). LED: green broadcasting, cyan listening.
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
    int16_t low_gain;
    int16_t high_gain;
} heard_t;

static message_t out;
static uint16_t counter;
static uint8_t listening;
static volatile uint8_t wanted_mode, mode_changed;
/* Messages heard since the last loop (message_rx runs in an interrupt on the robot). */
static heard_t heard[HEARD_SLOTS];
static volatile uint8_t heard_count, heard_dropped;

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
    set_motors(0, 0);
    set_color(RGB(0, 1, 0));
}

static void loop(void)
{
    if (mode_changed) {
        mode_changed = 0;
        listening = wanted_mode;
        heard_count = 0;
        set_color(listening ? RGB(0, 1, 1) : RGB(0, 1, 0));
    }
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
        printf("survey %u %d %d\n", batch[k].uid, batch[k].low_gain, batch[k].high_gain);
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
