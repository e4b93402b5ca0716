/* loop() prints the tick, then waits 100 ms (three ticks): it runs every fourth tick. A
 * spin-up's 15 ms takes no simulated time. */
#include <kilolib.h>
#include <stdio.h>

static void setup(void)
{
    spinup_motors();
    set_motors(kilo_turn_left, 0);
}

static void loop(void)
{
    printf("loop %lu\n", (unsigned long)kilo_ticks);
    delay(100);
    printf("after %lu\n", (unsigned long)kilo_ticks);
}

int main(void)
{
    kilo_init();
    kilo_start(setup, loop);
    return 0;
}
