/*
 * driver.c: steps the robots of one run through one tick, for the world (see kilo_host.h).
 *
 * Each robot's image (its globals and kilolib's) is copied into the library's robot section
 * before any of its code runs and copied back after, so one library serves every robot.
 * A library's robot section holds one robot at a time: every entry point takes the library's
 * lock, and the world gives each thread its own copy of the library.
 */
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "jansson.h"
#include "kilo_host.h"

#define KH_API __attribute__((visibility("default")))
#define KH_ABI_VERSION 1

/* The robot section's bounds (the linker defines them for the section named kilo_robot). */
extern char __start_kilo_robot[] __attribute__((weak, visibility("hidden")));
extern char __stop_kilo_robot[] __attribute__((weak, visibility("hidden")));
/* Kilombo's user data: REGISTER_USERDATA defines both; the runtime points mydata per robot. */
extern int UserdataSize __attribute__((weak, visibility("hidden")));
extern void *mydata __attribute__((weak, visibility("hidden")));

const kh_io_t *kh_io;
int64_t kh_index;
int64_t kh_tick;
int16_t (*kh_lighting)(double x, double y);
static char *(*kh_botinfo_fn)(void);
static json_t *(*kh_json_state_fn)(void);
static int (*kh_obstacles_fn)(double x, double y, double *dx, double *dy);
static void (*kh_reset_fn)(void);
static pthread_mutex_t kh_lock = PTHREAD_MUTEX_INITIALIZER;

/* Debug output: records of (tick, run, robot, length) followed by the bytes printed. */
typedef struct {
    int64_t tick;
    int32_t run, robot, length, unused;
} kh_record_t; /* 24 bytes */
static char *kh_debug;
static size_t kh_debug_used, kh_debug_cap;

static int64_t image_size(void)
{
    return __start_kilo_robot ? (int64_t)(__stop_kilo_robot - __start_kilo_robot) : 0;
}

static void swap_in(const kh_io_t *io, int64_t index)
{
    kh_io = io;
    kh_index = index;
    if (io->image_size)
        memcpy(__start_kilo_robot, io->images + index * io->image_size, (size_t)io->image_size);
}

static void swap_out(const kh_io_t *io, int64_t index)
{
    if (io->image_size)
        memcpy(io->images + index * io->image_size, __start_kilo_robot, (size_t)io->image_size);
}

/* Where tick falls in the robot's transmit period: 0 at its slots. */
static int64_t slot_offset(const kh_io_t *io, int64_t index, int64_t tick)
{
    int64_t offset = (tick - io->phase[index]) % io->period;
    return offset < 0 ? offset + io->period : offset;
}

static void deliver(const kh_io_t *io, int64_t index)
{
    int64_t count = io->inbox_count[index];
    for (int64_t k = 0; k < count && kilo_message_rx; k++) {
        int64_t slot = index * io->inbox_k + k;
        uint8_t type = io->inbox_type[slot];
        if (type >= SPECIAL) /* system commands are kilolib's own business */
            continue;
        message_t msg;
        memcpy(msg.data, io->inbox_data + slot * KH_MESSAGE_BYTES, KH_MESSAGE_BYTES);
        msg.type = type;
        msg.crc = io->inbox_crc ? (uint16_t)io->inbox_crc[slot] : message_crc(&msg);
        distance_measurement_t dist;
        dist.low_gain = dist.high_gain = io->inbox_dist[slot];
        kilo_message_rx(&msg, &dist);
    }
}

static void offer(const kh_io_t *io, int64_t index, int64_t offset)
{
    if (io->phase && offset != io->period - 1) /* the next tick is not the robot's slot */
        return;
    message_t *msg = kilo_message_tx ? kilo_message_tx() : NULL;
    int valid = msg && msg->crc == message_crc(msg); /* every receiver drops a bad CRC */
    io->offers[index] = (uint8_t)valid;
    if (valid) {
        memcpy(io->out_msg + index * KH_MESSAGE_BYTES, msg->data, KH_MESSAGE_BYTES);
        io->out_type[index] = msg->type;
    }
}

static void report(const kh_io_t *io, int64_t index, int64_t tick)
{
    io->motors[2 * index] = kh_robot.motor_left;
    io->motors[2 * index + 1] = kh_robot.motor_right;
    int8_t state = io->colour_state ? io->colour_state[kh_robot.colour & 63] : (int8_t)kh_robot.colour;
    io->state[index] = state;
    if (io->success_state >= 0 && state == io->success_state) {
        if (io->success_tick[index] < 0)
            io->success_tick[index] = tick;
    } else {
        io->success_tick[index] = -1;
    }
}

/* One robot's tick: transmit success, (setup() first,) messages in, loop(), motors and LED
 * out, the message for the next slot out. */
static void step_robot(const kh_io_t *io, int64_t index, int64_t tick)
{
    kilo_ticks = (uint32_t)tick;
    int64_t offset = io->phase ? slot_offset(io, index, tick) : 0;
    if (io->phase && offset == 0 && io->offers[index] && kilo_message_tx_success)
        kilo_message_tx_success();
    if (!kh_robot.started) { /* the first tick: kilolib runs setup() as it starts running */
        kh_robot.started = 1;
        if (kh_robot.setup)
            kh_robot.setup();
    }
    deliver(io, index);
    if (!io->halted[index] && kh_robot.loop && tick >= kh_robot.resume_tick)
        kh_robot.loop();
    report(io, index, tick);
    offer(io, index, offset);
}

KH_API int64_t kh_abi_version(void)
{
    return KH_ABI_VERSION;
}

KH_API int64_t kh_image_size(void)
{
    return image_size();
}

KH_API void *kh_image_base(void)
{
    return __start_kilo_robot;
}

KH_API int64_t kh_userdata_size(void)
{
    return (&UserdataSize && &mydata) ? UserdataSize : 0;
}

/* Boot robots of runs r0..r1-1 from their (fresh) images: seeds, user data, main(). */
KH_API void kh_reset_runs(const kh_io_t *io, int64_t r0, int64_t r1)
{
    pthread_mutex_lock(&kh_lock);
    for (int64_t r = r0; r < r1; r++) {
        for (int64_t i = 0; i < io->robots; i++) {
            int64_t index = r * io->robots + i;
            swap_in(io, index);
            kh_tick = 0;
            kh_robot.hard_state = io->seeds[2 * index];
            kh_robot.soft_state = (uint32_t)io->seeds[2 * index + 1];
            if (&mydata && io->userdata)
                mydata = io->userdata + index * io->userdata_stride;
            kilo_program_main();
            swap_out(io, index);
        }
    }
    pthread_mutex_unlock(&kh_lock);
}

/* One tick of every robot of run r (the world has sensed; it moves the robots next). */
KH_API void kh_step_run(const kh_io_t *io, int64_t r, int64_t tick)
{
    pthread_mutex_lock(&kh_lock);
    kh_tick = tick;
    for (int64_t i = 0; i < io->robots; i++) {
        int64_t index = r * io->robots + i;
        swap_in(io, index);
        step_robot(io, index, tick);
        swap_out(io, index);
    }
    pthread_mutex_unlock(&kh_lock);
}

/* After the world moved run r's robots: Kilombo's obstacles push them out of obstacles. */
KH_API void kh_after_motion_run(const kh_io_t *io, int64_t r, int64_t tick)
{
    (void)tick;
    if (!kh_obstacles_fn || !io->x)
        return;
    pthread_mutex_lock(&kh_lock);
    for (int64_t i = 0; i < io->robots; i++) {
        int64_t index = r * io->robots + i;
        double dx = 0.0, dy = 0.0;
        if (kh_obstacles_fn(io->x[index], io->y[index], &dx, &dy)) {
            io->x[index] += dx;
            io->y[index] += dy;
        }
    }
    pthread_mutex_unlock(&kh_lock);
}

KH_API int64_t kh_has_obstacles(void)
{
    return kh_obstacles_fn != NULL;
}

static int64_t copy_text(const char *text, char *buffer, int64_t size)
{
    int64_t length = text ? (int64_t)strlen(text) : -1;
    if (length >= 0 && size > 0) {
        int64_t n = length < size - 1 ? length : size - 1;
        memcpy(buffer, text, (size_t)n);
        buffer[n] = 0;
    }
    return length;
}

/* Kilombo's botinfo text of one robot (-1 if the program has none); its length. */
KH_API int64_t kh_botinfo(const kh_io_t *io, int64_t index, char *buffer, int64_t size)
{
    if (!kh_botinfo_fn)
        return -1;
    pthread_mutex_lock(&kh_lock);
    swap_in(io, index);
    int64_t length = copy_text(kh_botinfo_fn(), buffer, size);
    swap_out(io, index);
    pthread_mutex_unlock(&kh_lock);
    return length;
}

/* Kilombo's json_state of one robot as JSON text (-1 if the program has none); its length. */
KH_API int64_t kh_json_state(const kh_io_t *io, int64_t index, char *buffer, int64_t size)
{
    if (!kh_json_state_fn)
        return -1;
    pthread_mutex_lock(&kh_lock);
    swap_in(io, index);
    json_t *state = kh_json_state_fn();
    swap_out(io, index);
    pthread_mutex_unlock(&kh_lock);
    char *text = json_dumps(state, 0);
    json_decref(state);
    int64_t length = copy_text(text, buffer, size);
    free(text);
    return length;
}

/* Debug output so far: its size in bytes, then take it (the buffer is emptied). */
KH_API int64_t kh_debug_size(void)
{
    return (int64_t)kh_debug_used;
}

KH_API void kh_debug_take(char *destination)
{
    pthread_mutex_lock(&kh_lock);
    memcpy(destination, kh_debug, kh_debug_used);
    kh_debug_used = 0;
    pthread_mutex_unlock(&kh_lock);
}

static void debug_append(const void *bytes, size_t n)
{
    if (kh_debug_used + n > kh_debug_cap) {
        size_t cap = kh_debug_cap ? kh_debug_cap : 4096;
        while (cap < kh_debug_used + n)
            cap *= 2;
        char *grown = realloc(kh_debug, cap);
        if (!grown)
            return;
        kh_debug = grown;
        kh_debug_cap = cap;
    }
    memcpy(kh_debug + kh_debug_used, bytes, n);
    kh_debug_used += n;
}

/* printf on the host: the text goes to the robot's debug output, as on its serial port. */
KH_API int kilo_host_printf(const char *format, ...)
{
    char small[256];
    va_list args;
    va_start(args, format);
    int length = vsnprintf(small, sizeof small, format, args);
    va_end(args);
    if (length < 0)
        return length;
    char *text = small;
    if ((size_t)length >= sizeof small) {
        text = malloc((size_t)length + 1);
        if (!text)
            return -1;
        va_start(args, format);
        vsnprintf(text, (size_t)length + 1, format, args);
        va_end(args);
    }
    int64_t robots = kh_io ? kh_io->robots : 1;
    kh_record_t record = {kh_tick, (int32_t)(kh_index / robots), (int32_t)(kh_index % robots),
                          length, 0};
    debug_append(&record, sizeof record);
    debug_append(text, (size_t)length);
    if (text != small)
        free(text);
    return length;
}

/* exit() on the host halts this robot's program (its loop() is not called again). */
KH_API void kilo_host_exit(int status)
{
    (void)status;
    kh_io->halted[kh_index] = 1;
}

/* EEPROM access (avr/eeprom.h on the host): the robot's own 1 KiB. */
static uint8_t *eeprom_at(const void *address)
{
    return kh_io->eeprom + kh_index * EEPROM_SIZE + ((uintptr_t)address & (EEPROM_SIZE - 1));
}

KH_API uint8_t kh_eeprom_read_byte(const uint8_t *address)
{
    return *eeprom_at(address);
}

KH_API void kh_eeprom_write_byte(uint8_t *address, uint8_t value)
{
    *eeprom_at(address) = value;
}

KH_API void kh_eeprom_read_block(void *destination, const void *source, size_t n)
{
    for (size_t k = 0; k < n; k++)
        ((uint8_t *)destination)[k] = *eeprom_at((const uint8_t *)source + k);
}

KH_API void kh_eeprom_write_block(const void *source, void *destination, size_t n)
{
    for (size_t k = 0; k < n; k++)
        *eeprom_at((uint8_t *)destination + k) = ((const uint8_t *)source)[k];
}

/* Kilombo's SET_CALLBACK (kilombo.h). */
KH_API void kilombo_set_botinfo(char *(*fn)(void))
{
    kh_botinfo_fn = fn;
}

KH_API void kilombo_set_json_state(json_t *(*fn)(void))
{
    kh_json_state_fn = fn;
}

KH_API void kilombo_set_lighting(int16_t (*fn)(double x, double y))
{
    kh_lighting = fn;
}

KH_API void kilombo_set_obstacles(int (*fn)(double x, double y, double *dx, double *dy))
{
    kh_obstacles_fn = fn;
}

KH_API void kilombo_set_reset(void (*fn)(void))
{
    kh_reset_fn = fn;
}

/* Kilombo's reset callback of one robot (F6 in Kilombo): 0 if the program has none. */
KH_API int64_t kh_call_reset(const kh_io_t *io, int64_t index)
{
    if (!kh_reset_fn)
        return 0;
    pthread_mutex_lock(&kh_lock);
    swap_in(io, index);
    kh_reset_fn();
    swap_out(io, index);
    pthread_mutex_unlock(&kh_lock);
    return 1;
}
