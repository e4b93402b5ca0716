/* A board test program (not kilolib): a busy loop that counts in GPIOR0..2 and blinks the
 * LED red and green, what the benchmark and the upload test run. */
#include <avr/io.h>
#include <stdint.h>

#ifndef GREEN
#define GREEN 0
#endif

int main(void) {
    volatile uint32_t count = 0;
    if (GREEN)
        DDRC |= (1 << 2) | (1 << 3); /* green 3 */
    else
        DDRD |= (1 << 4) | (1 << 5); /* red 3 */
    for (;;) {
        count++;
        GPIOR0 = count & 0xFF;
        GPIOR1 = (count >> 8) & 0xFF;
        GPIOR2 = (count >> 16) & 0xFF;
    }
}
