/* A board test program (not kilolib): drives the motors from the calibration in EEPROM,
 * shows a colour on the LED's six DDR bits and keeps the ambient-light reading in GPIOR1/2.
 * MOVE (compile-time): 0 stop, 1 pivot left (ccw motor), 2 pivot right, 3 straight.
 * COLOUR: the RGB levels as kilolib's RGB(r, g, b) packs them (2 bits each). */
#include <avr/eeprom.h>
#include <avr/io.h>
#include <stdint.h>
#include "eeprom_map.h"

#ifndef MOVE
#define MOVE 0
#endif
#ifndef COLOUR
#define COLOUR 0
#endif

static uint8_t read(uint16_t address) { return eeprom_read_byte((const uint8_t *)address); }

static uint16_t adc(uint8_t channel) {
    ADMUX = channel;
    ADCSRA = (1 << ADEN) | (1 << ADPS1) | (1 << ADPS0);
    ADCSRA |= (1 << ADSC);
    while (ADCSRA & (1 << ADSC)) {
    }
    return ADCW;
}

int main(void) {
    TCCR2A = (1 << COM2A1) | (1 << COM2B1) | (1 << WGM20);
    TCCR2B = (1 << CS01);
    DDRB |= (1 << 3);
    DDRD |= (1 << 3);
    uint8_t ccw = 0, cw = 0;
    if (MOVE == 1) ccw = read(EEPROM_TURN_LEFT);
    if (MOVE == 2) cw = read(EEPROM_TURN_RIGHT);
    if (MOVE == 3) {
        ccw = read(EEPROM_STRAIGHT_LEFT);
        cw = read(EEPROM_STRAIGHT_RIGHT);
    }
    OCR2A = ccw;
    OCR2B = cw;
    uint8_t rgb = COLOUR;
    if (rgb & (1 << 0)) DDRD |= (1 << 5);
    if (rgb & (1 << 1)) DDRD |= (1 << 4);
    if (rgb & (1 << 2)) DDRC |= (1 << 3);
    if (rgb & (1 << 3)) DDRC |= (1 << 2);
    if (rgb & (1 << 4)) DDRC |= (1 << 5);
    if (rgb & (1 << 5)) DDRC |= (1 << 4);
    for (;;) {
        uint16_t light = adc(7);
        uint16_t battery = adc(6);
        GPIOR1 = light & 0xFF;
        GPIOR2 = light >> 8;
        OCR0A = battery & 0xFF; /* the battery reading's low byte, for the test */
        OCR0B = battery >> 8;
    }
}
