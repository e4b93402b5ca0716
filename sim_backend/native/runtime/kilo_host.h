/*
 * kilo_host.h: what the host runtime's two halves share.
 *
 * robot.c implements kilolib's API; its globals (kilolib's own, such as kilo_ticks and the
 * callbacks, and the robot's motors, LED and random state) are gathered with the program's
 * globals into one section, the robot image, which driver.c swaps in and out per robot. The
 * driver steps every robot of a run for one tick per call, against the world's arrays
 * described by a kh_io_t (built by sim_backend/native/controller.py; every field 8 bytes).
 */
#ifndef KILO_HOST_H
#define KILO_HOST_H

#include <stddef.h>
#include <stdint.h>

#include "eeprom_map.h"
#include "kilolib.h"

/* The data bytes of kilolib's message_t. */
#define KH_MESSAGE_BYTES sizeof(((message_t *)0)->data)

typedef struct {
    int64_t runs, robots, inbox_k, period;
    const int64_t *phase;        /* (runs, robots) transmit phase; NULL: offer every tick */
    const int16_t *light;        /* (runs, robots) get_ambientlight() of this tick */
    const int16_t *inbox_count;  /* (runs, robots) */
    const uint8_t *inbox_data;   /* (runs, robots, K, 9) */
    const uint8_t *inbox_type;   /* (runs, robots, K) */
    const int16_t *inbox_dist;   /* (runs, robots, K) estimate_distance() in mm */
    const int64_t *inbox_crc;    /* (runs, robots, K) the CRCs, or NULL: computed here */
    uint8_t *motors;             /* (runs, robots, 2) left, right */
    uint8_t *out_msg;            /* (runs, robots, 9) */
    uint8_t *out_type;           /* (runs, robots) */
    uint8_t *offers;             /* (runs, robots) bool: a message for the next slot */
    int8_t *state;               /* (runs, robots) display state */
    double *x, *y;               /* (runs, robots) mm; NULL when stepped without a world */
    const double *cos_theta, *sin_theta;
    const double *sensor_offset; /* one value, mm ahead of the centre */
    uint8_t *images;             /* (runs, robots, image_size) */
    int64_t image_size;
    uint8_t *userdata;           /* (runs, robots, userdata_stride) or NULL */
    int64_t userdata_stride;
    uint8_t *eeprom;             /* (runs, robots, 1024) */
    const uint64_t *seeds;       /* (runs, robots, 2) rand_hard and rand_soft seeds */
    int64_t *success_tick;       /* (runs, robots) tick the success state began, -1 */
    const int8_t *colour_state;  /* 64 entries: LED colour -> display state */
    int64_t success_state;       /* the display state that means success, -1: none */
    int64_t voltage;             /* get_voltage() */
    uint8_t *halted;             /* (runs, robots) the program called exit() */
} kh_io_t;

/* The robot's private part of its image (robot.c). */
typedef struct {
    uint8_t motor_left, motor_right, colour, started;
    void (*setup)(void);
    void (*loop)(void);
    int64_t resume_tick;   /* loop() is not called before this tick (delay) */
    uint64_t hard_state;   /* rand_hard() stream */
    uint32_t soft_state;   /* rand_soft() generator */
} kh_robot_t;

extern kh_robot_t kh_robot;

/* The robot being run (driver.c); valid while a robot is swapped in. */
extern const kh_io_t *kh_io;
extern int64_t kh_index;   /* run * robots + robot */
extern int64_t kh_tick;

/* Kilombo callbacks (driver.c, one set per loaded library). */
extern int16_t (*kh_lighting)(double x, double y);

int kilo_program_main(void);

#endif /* KILO_HOST_H */
