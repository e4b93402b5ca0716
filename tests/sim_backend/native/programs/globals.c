/* Each robot keeps its own globals and statics: every tick it adds uid + 1 to a counter. */
#include <kilolib.h>
#include <stdio.h>

static uint32_t counter;
uint32_t exported_total = 5;

static void setup(void)
{
    counter = 0;
}

static void loop(void)
{
    static uint32_t calls;
    calls++;
    counter += kilo_uid + 1;
    exported_total += 1;
    if (kilo_ticks == 20)
        printf("uid %u counter %lu calls %lu total %lu\n", kilo_uid, (unsigned long)counter,
               (unsigned long)calls, (unsigned long)exported_total);
}

int main(void)
{
    kilo_init();
    kilo_start(setup, loop);
    return 0;
}
