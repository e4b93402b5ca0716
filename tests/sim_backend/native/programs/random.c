/* Prints three rand_soft() and three rand_hard() bytes in setup(). */
#include <kilolib.h>
#include <stdio.h>

static void setup(void)
{
    uint8_t s0 = rand_soft(), s1 = rand_soft(), s2 = rand_soft();
    uint8_t h0 = rand_hard(), h1 = rand_hard(), h2 = rand_hard();
    printf("soft %u %u %u hard %u %u %u\n", s0, s1, s2, h0, h1, h2);
}

static void loop(void) {}

int main(void)
{
    kilo_init();
    kilo_start(setup, loop);
    return 0;
}
