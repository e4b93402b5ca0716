/* In Kilombo's style: a hop-count gradient from the robot with uid 0, its state in user data,
 * the simulator's callbacks (botinfo, json_state, and lighting: the light is the robot's x
 * in mm, so it can print where it stands). */
#include <kilombo.h>

#ifdef SIMULATOR
#include <stdio.h>
#endif

typedef struct {
    uint16_t gradient;
    uint16_t heard;
    int16_t light;
    message_t msg;
} USERDATA;

REGISTER_USERDATA(USERDATA)

static void update_message(void)
{
    mydata->msg.type = NORMAL;
    mydata->msg.data[0] = mydata->gradient & 0xFF;
    mydata->msg.data[1] = mydata->gradient >> 8;
    mydata->msg.crc = message_crc(&mydata->msg);
}

static message_t *message_tx(void)
{
    return mydata->gradient == UINT16_MAX ? 0 : &mydata->msg;
}

static void message_rx(message_t *m, distance_measurement_t *d)
{
    (void)d;
    uint16_t value = m->data[0] | (m->data[1] << 8);
    mydata->heard++;
    if (value + 1 < mydata->gradient) {
        mydata->gradient = value + 1;
        update_message();
    }
}

static void setup(void)
{
    mydata->gradient = kilo_uid == 0 ? 0 : UINT16_MAX;
    mydata->heard = 0;
    update_message();
}

static void loop(void)
{
    mydata->light = get_ambientlight();
    set_color(mydata->gradient == UINT16_MAX ? RGB(0, 0, 0) : RGB(0, 1, 0));
}

#ifdef SIMULATOR
static char botinfo_text[64];

static char *botinfo(void)
{
    snprintf(botinfo_text, sizeof botinfo_text, "uid %u gradient %u", kilo_uid, mydata->gradient);
    return botinfo_text;
}

static json_t *json_state(void)
{
    json_t *state = json_object();
    json_object_set_new(state, "gradient", json_integer(mydata->gradient));
    json_object_set_new(state, "heard", json_integer(mydata->heard));
    json_object_set_new(state, "light", json_integer(mydata->light));
    return state;
}

static int16_t light_at(double x, double y)
{
    (void)y;
    return (int16_t)x;
}
#endif

int main(void)
{
    kilo_init();
    kilo_message_rx = message_rx;
    kilo_message_tx = message_tx;
    SET_CALLBACK(botinfo, botinfo);
    SET_CALLBACK(json_state, json_state);
    SET_CALLBACK(lighting, light_at);
    kilo_start(setup, loop);
    return 0;
}
