/*
 * debug_serial.h: printf to the robot's debug serial port (38400 baud, 8N1, on the UART a
 * wired robot shares with the PC). On the host the runtime captures printf per robot instead,
 * and debug_serial_init() does nothing. Include it in one source file of a program.
 */
#ifndef KILOSTATION_DEBUG_SERIAL_H
#define KILOSTATION_DEBUG_SERIAL_H

#include <stdio.h>

#ifdef __AVR__
#include <avr/io.h>

#define DEBUG_SERIAL_BAUD 38400UL

static int debug_serial_put(char c, FILE *stream)
{
    (void)stream;
    while (!(UCSR0A & (1 << UDRE0)))
        ;
    UDR0 = (uint8_t)c;
    return 0;
}

static FILE debug_serial_stream = FDEV_SETUP_STREAM(debug_serial_put, NULL, _FDEV_SETUP_WRITE);

/* Transmitter on, 8N1 at DEBUG_SERIAL_BAUD, stdout to the port. */
static void debug_serial_init(void)
{
    DDRD |= (1 << 1);
    UBRR0 = (uint16_t)(F_CPU / (16UL * DEBUG_SERIAL_BAUD) - 1);
    UCSR0A = 0;
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
    UCSR0B = (1 << TXEN0);
    stdout = &debug_serial_stream;
}
#else
static void debug_serial_init(void) {}
#endif

#endif /* KILOSTATION_DEBUG_SERIAL_H */
