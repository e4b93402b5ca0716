/*
 * A link-time double of kilolib for the build tests: it defines every name of
 * firmware/include/kilolib.h so that `make -C firmware KILOLIB=...` can compile, link and
 * convert the images without a kilolib checkout. It drives no hardware; it is not kilolib.
 */
#include "kilolib.h"

volatile uint32_t kilo_ticks;
volatile uint16_t kilo_tx_period;
uint16_t kilo_uid;
uint8_t kilo_turn_left, kilo_turn_right, kilo_straight_left, kilo_straight_right;
uint16_t kilo_irhigh[14], kilo_irlow[14];
message_rx_t kilo_message_rx;
message_tx_t kilo_message_tx;
message_tx_success_t kilo_message_tx_success;

void kilo_init(void) {}
void kilo_start(void (*setup)(void), void (*loop)(void))
{
    setup();
    for (;;)
        loop();
}
void delay(uint16_t ms) { (void)ms; }
int16_t get_ambientlight(void) { return 0; }
int16_t get_voltage(void) { return 0; }
int16_t get_temperature(void) { return 0; }
void set_motors(uint8_t left, uint8_t right) { (void)left; (void)right; }
void spinup_motors(void) {}
void set_color(uint8_t color) { (void)color; }
uint8_t rand_hard(void) { return 0; }
uint8_t rand_soft(void) { return 0; }
void rand_seed(uint8_t seed) { (void)seed; }
uint8_t estimate_distance(const distance_measurement_t *dist) { return (uint8_t)dist->high_gain; }
uint16_t message_crc(const message_t *msg) { return msg->type; }
