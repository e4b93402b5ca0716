/*
 * Included before every program built for the host: printf goes to the robot's debug output
 * (as on its serial port) and exit() halts only this robot's program.
 */
#ifndef KILO_HOST_PRELUDE_H
#define KILO_HOST_PRELUDE_H

#include <stdio.h>
#include <stdlib.h>

int kilo_host_printf(const char *format, ...);
void kilo_host_exit(int status);

#define printf kilo_host_printf
#define exit(status) kilo_host_exit(status)

#endif /* KILO_HOST_PRELUDE_H */
