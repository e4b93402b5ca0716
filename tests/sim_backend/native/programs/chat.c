/* Says its uid; counts its successful transmissions; prints what it hears and how far.
 * BAD_CRC 1: sends without a valid CRC (receivers must drop it). */
#include <kilolib.h>
#include <stdio.h>

#ifndef BAD_CRC
#define BAD_CRC 0
#endif

static message_t msg;
static uint16_t sent;

static message_t *message_tx(void)
{
    return &msg;
}

static void message_tx_success(void)
{
    sent++;
    printf("sent %u at %lu\n", sent, (unsigned long)kilo_ticks);
}

static void message_rx(message_t *m, distance_measurement_t *d)
{
    printf("heard %u type %u crc %u at %u mm\n", m->data[0] | (m->data[1] << 8), m->type,
           m->crc == message_crc(m), estimate_distance(d));
}

static void setup(void)
{
    msg.type = 7;
    msg.data[0] = (uint8_t)(kilo_uid & 0xFF);
    msg.data[1] = (uint8_t)(kilo_uid >> 8);
    msg.crc = message_crc(&msg) + BAD_CRC;
}

static void loop(void) {}

int main(void)
{
    kilo_init();
    kilo_message_rx = message_rx;
    kilo_message_tx = message_tx;
    kilo_message_tx_success = message_tx_success;
    kilo_start(setup, loop);
    return 0;
}
