/* Drives forward; at tick 5 it says so and calls exit(): its loop runs no more. */
#include <kilolib.h>
#include <stdio.h>
#include <stdlib.h>

static void setup(void)
{
    set_motors(kilo_straight_left, kilo_straight_right);
}

static void loop(void)
{
    printf("tick %lu\n", (unsigned long)kilo_ticks);
    if (kilo_ticks == 5)
        exit(0);
}

int main(void)
{
    kilo_init();
    kilo_start(setup, loop);
    return 0;
}
