/* In Kilombo's style: robots drive straight; an obstacles callback keeps them at x <= 100. */
#include <kilombo.h>

typedef struct {
    uint8_t started;
} USERDATA;

REGISTER_USERDATA(USERDATA)

static void setup(void)
{
    mydata->started = 1;
}

static void loop(void)
{
    set_motors(kilo_straight_left, kilo_straight_right);
}

#ifdef SIMULATOR
static int fence(double x, double y, double *dx, double *dy)
{
    (void)y;
    if (x <= 100.0)
        return 0;
    *dx = 100.0 - x;
    *dy = 0.0;
    return 1;
}
#endif

int main(void)
{
    kilo_init();
    SET_CALLBACK(obstacles, fence);
    kilo_start(setup, loop);
    return 0;
}
