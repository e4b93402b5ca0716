/* A board test program (not kilolib): power-down sleep woken by the watchdog every 8 s, as
 * kilolib's SLEEPING state does; counts its wake-ups in GPIOR0. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>

ISR(WDT_vect) { wdt_disable(); }

int main(void) {
    GPIOR0 = 0;
    for (;;) {
        cli();
        wdt_reset();
        MCUSR &= ~(1 << WDRF);
        WDTCSR = (1 << WDCE) | (1 << WDE);
        WDTCSR = (1 << WDIE) | (1 << WDP3) | (1 << WDP0); /* interrupt after 8 s */
        set_sleep_mode(SLEEP_MODE_PWR_DOWN);
        sleep_enable();
        sei();
        sleep_cpu();
        sleep_disable();
        GPIOR0++;
    }
}
