/*
 * The thesis's pseudo-vector-motion controllers (PVM, CPVM, S-CPVM, CS-CPVM) and RW-PVM, the
 * roulette-wheel combination it proposes, as one kilolib program; firmware/pvm.c, cpvm.c,
 * s_cpvm.c, cs_cpvm.c and rw_pvm.c choose the algorithm. The rules are
 * those of sim_backend/controllers/pvm.py, tick for tick (a test runs both in one world):
 *
 * - every kilo_tick the light reading L is compared with the last differing reading: lower is
 *   BETTER, higher WORSE (L and its tick are remembered), equal NONE, or SUCCESS when the
 *   success rule holds. (PVM_CLASSIFY_STEP 1: each decision compares with the reading at the
 *   previous decision instead.)
 * - a decision every PVM_STEP_TICKS; a turn-around lasts PVM_TURN_AROUND_TICKS.
 *   PVM: BETTER -> forward, else turn. CPVM family: BETTER -> forward; NONE -> forward three
 *   steps running, a turn on the fourth; WORSE -> (reverse the turn direction if the previous
 *   step was not WORSE and the last motion was a turn) then turn around.
 * - success: PVM the same reading for PVM_SUCCESS_TICKS ticks (it stops while it holds);
 *   CPVM the reading at its own best that long; S-CPVM at nBest (the lowest reading measured
 *   or heard) that long, or within PVM_COLLISION_MM of a robot that says it succeeded;
 *   CS-CPVM as S-CPVM, but from tick PVM_CUMULATIVE_FROM on the ticks at nBest accumulate
 *   across visits (restarting when nBest changes). CPVM-family successes stop for good.
 * - RW-PVM: each decision spins a roulette wheel (two rand_hard() bytes, lib/roulette.c) for
 *   the factor of the step: momentum (forward), cognition (CPVM's reaction to the class) or
 *   social (towards the neighbour whose message brought nBest: forward while its distance
 *   shrinks, a turn when it grew). Social is available while that neighbour was heard within
 *   PVM_SOCIAL_MEMORY ticks and reported a reading better than ours; else its weight goes to
 *   the others. Success as CS-CPVM's.
 * - collisions: a message from closer than PVM_COLLISION_MM: the lower uid goes forward, the
 *   other stops for that tick.
 * Messages (type NORMAL): reading u16 (low byte first), uid u16, collision-wait, success.
 * The LED shows the search state (colours below; the simulator reads them as states).
 *
 * Compile-time options (the Python controller's options of the same names):
 *   PVM_ALGORITHM          PVM_ALG_PVM, PVM_ALG_CPVM, PVM_ALG_SCPVM, PVM_ALG_CSCPVM or
 *                          PVM_ALG_RWPVM
 *   PVM_W_MOMENTUM, PVM_W_COGNITIVE, PVM_W_SOCIAL  RW-PVM's weights as integer shares of
 *                          10000 (PVMConfig.weights)    PVM_SOCIAL_MEMORY  64
 *   PVM_CLASSIFY_STEP      0: classify every tick (the published code), 1: once per step
 *   PVM_STEP_TICKS         10     PVM_TURN_AROUND_TICKS  256    PVM_SUCCESS_TICKS 300
 *   PVM_CUMULATIVE_FROM    3500   PVM_COLLISION_MM       40
 *   PVM_INITIAL_TURN       PVM_TURN_RANDOM (rand_soft(), the same on every robot that starts
 *                          from the same seed), PVM_TURN_LEFT or PVM_TURN_RIGHT
 *   PVM_UID0_ONLY          1: only uid 0 transmits, as the published code does
 */
#include <kilolib.h>

#ifdef __AVR__
#include <util/atomic.h>
#define PVM_ATOMIC ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
#else
#define PVM_ATOMIC
#endif

#define PVM_ALG_PVM 0
#define PVM_ALG_CPVM 1
#define PVM_ALG_SCPVM 2
#define PVM_ALG_CSCPVM 3
#define PVM_ALG_RWPVM 4
#define PVM_TURN_RANDOM 0
#define PVM_TURN_LEFT 1
#define PVM_TURN_RIGHT 2

#ifndef PVM_ALGORITHM
#error "define PVM_ALGORITHM (PVM_ALG_PVM .. PVM_ALG_CSCPVM), as firmware/pvm.c and its siblings do"
#endif
#ifndef PVM_CLASSIFY_STEP
#define PVM_CLASSIFY_STEP 0
#endif
#ifndef PVM_STEP_TICKS
#define PVM_STEP_TICKS 10
#endif
#ifndef PVM_TURN_AROUND_TICKS
#define PVM_TURN_AROUND_TICKS 256
#endif
#ifndef PVM_SUCCESS_TICKS
#define PVM_SUCCESS_TICKS 300
#endif
#ifndef PVM_CUMULATIVE_FROM
#define PVM_CUMULATIVE_FROM 3500
#endif
#ifndef PVM_COLLISION_MM
#define PVM_COLLISION_MM 40
#endif
#ifndef PVM_INITIAL_TURN
#define PVM_INITIAL_TURN PVM_TURN_RANDOM
#endif
#ifndef PVM_UID0_ONLY
#define PVM_UID0_ONLY 0
#endif
#ifndef PVM_W_MOMENTUM
#define PVM_W_MOMENTUM 2500
#endif
#ifndef PVM_W_COGNITIVE
#define PVM_W_COGNITIVE 5000
#endif
#ifndef PVM_W_SOCIAL
#define PVM_W_SOCIAL 2500
#endif
#ifndef PVM_SOCIAL_MEMORY
#define PVM_SOCIAL_MEMORY 64
#endif
#define PVM_ROULETTE (PVM_ALGORITHM == PVM_ALG_RWPVM)

#define PVM_SOCIAL (PVM_ALGORITHM >= PVM_ALG_SCPVM)
#define INITIAL_READING 1023

#include "roulette.c"

/* The search state on the LED. */
#define COLOUR_FORWARD RGB(0, 1, 0)
#define COLOUR_TURN RGB(0, 0, 1)
#define COLOUR_TURN_AROUND RGB(1, 0, 1)
#define COLOUR_COLLISION_WAIT RGB(1, 0, 0)
#define COLOUR_SUCCESS RGB(1, 1, 1)

enum { MOTION_STOP, MOTION_FORWARD, MOTION_LEFT, MOTION_RIGHT };
enum { CLASS_NONE, CLASS_BETTER, CLASS_WORSE, CLASS_SUCCESS };

static uint32_t last_tick;      /* the tick the search last ran (once per kilo_tick) */
static int16_t last_diff;       /* the last reading that differed from its predecessor */
static int16_t best;            /* the lowest reading measured */
static int16_t nbest;           /* the lowest reading measured or heard */
static int16_t last_reading;
static int16_t prev_decision;   /* the reading at the previous decision (PVM_CLASSIFY_STEP) */
static uint32_t count;          /* ticks towards success */
static uint32_t step_end;       /* the tick of the next decision */
static uint8_t succeeded;
static uint8_t motion;
static uint8_t turn_dir;
static uint8_t none_steps;
static uint8_t prev_worse;
static uint8_t turn_around;
static uint8_t applied_left, applied_right;
static message_t out;

/* What this tick's messages said, gathered by message_rx (an interrupt on the robot). */
static volatile uint16_t heard_min;
static volatile uint8_t heard_join, heard_yield, heard_go_on;

/* RW-PVM: the neighbour followed (the one whose message brought nBest), its reported
 * reading, the last two distances measured to it and the tick it was last heard. */
static volatile int32_t soc_uid;
static volatile int16_t soc_reading, soc_dist, soc_prev;
static volatile uint8_t heard_target;
static uint32_t soc_tick;

/* The search message; its CRC is recomputed only when its contents change. */
static void write_message(int16_t reading, uint8_t wait, uint8_t success)
{
    uint8_t data[6] = {(uint8_t)(reading & 0xFF), (uint8_t)((reading >> 8) & 0xFF),
                       (uint8_t)(kilo_uid & 0xFF), (uint8_t)(kilo_uid >> 8), wait, success};
    uint8_t same = out.type == NORMAL && out.crc != 0;
    for (uint8_t k = 0; k < 6 && same; k++)
        same = out.data[k] == data[k];
    if (same)
        return;
    PVM_ATOMIC
    {
        out.type = NORMAL;
        for (uint8_t k = 0; k < 6; k++)
            out.data[k] = data[k];
        out.data[6] = out.data[7] = out.data[8] = 0;
        out.crc = message_crc(&out);
    }
}

/* Drive with the robot's calibrated values; a motor starting from rest spins up first. */
static void apply_motion(uint8_t m)
{
    uint8_t left = 0, right = 0;
    if (m == MOTION_FORWARD) {
        left = kilo_straight_left;
        right = kilo_straight_right;
    } else if (m == MOTION_LEFT) {
        left = kilo_turn_left;
    } else if (m == MOTION_RIGHT) {
        right = kilo_turn_right;
    }
    uint8_t start_left = left && !applied_left, start_right = right && !applied_right;
    if (start_left || start_right) {
        set_motors(start_left ? 255 : left, start_right ? 255 : right);
        delay(15);
    }
    set_motors(left, right);
    applied_left = left;
    applied_right = right;
}

static message_t *message_tx(void)
{
    return &out;
}

static void message_rx(message_t *msg, distance_measurement_t *dist)
{
    if (msg->type != NORMAL)
        return;
    if (PVM_ALGORITHM != PVM_ALG_PVM && succeeded)
        return;
    uint16_t reading = (uint16_t)(msg->data[0] | (msg->data[1] << 8));
    uint16_t uid = (uint16_t)(msg->data[2] | (msg->data[3] << 8));
    uint8_t close = estimate_distance(dist) < PVM_COLLISION_MM;
    if (PVM_SOCIAL) {
        uint8_t d = estimate_distance(dist);
        if (PVM_ROULETTE && reading < heard_min && (int32_t)reading < (int32_t)nbest) {
            soc_uid = uid;
            soc_reading = (int16_t)reading;
            soc_dist = d;
            soc_prev = -1;
            heard_target = 1;
        } else if (PVM_ROULETTE && (int32_t)uid == soc_uid) {
            soc_prev = soc_dist;
            soc_dist = d;
            heard_target = 1;
        }
        if (reading < heard_min)
            heard_min = reading;
        if (msg->data[5] && close)
            heard_join = 1;
    }
    if (close) {
        if (kilo_uid > uid)
            heard_yield = 1;
        else if (kilo_uid < uid)
            heard_go_on = 1;
    }
}

/* A decision at tick: the next motion and when the step ends. */
static void decide(uint32_t tick, int16_t reading, uint8_t cls)
{
    uint8_t dcls = cls;
    if (PVM_CLASSIFY_STEP) {
        dcls = reading < prev_decision ? CLASS_BETTER
             : reading > prev_decision ? CLASS_WORSE
                                       : CLASS_NONE;
        prev_decision = reading;
    }
    uint8_t last_was_turn = motion == MOTION_LEFT || motion == MOTION_RIGHT;
    uint32_t length = PVM_STEP_TICKS;
    uint8_t factor = FACTOR_COGNITIVE;
    if (PVM_ROULETTE) {
        uint8_t available = soc_uid >= 0 && tick - soc_tick <= PVM_SOCIAL_MEMORY &&
                            soc_reading < reading;
        factor = roulette_spin(available);
    }
    if (PVM_ALGORITHM == PVM_ALG_PVM) {
        motion = dcls == CLASS_BETTER ? MOTION_FORWARD : turn_dir;
    } else if (factor == FACTOR_MOMENTUM) {
        motion = MOTION_FORWARD;
    } else if (factor == FACTOR_SOCIAL) {
        uint8_t grew = soc_prev >= 0 && soc_dist > soc_prev;
        soc_prev = soc_dist;
        motion = grew ? turn_dir : MOTION_FORWARD;
    } else if (dcls == CLASS_BETTER) {
        motion = MOTION_FORWARD;
        none_steps = 0;
        prev_worse = 0;
    } else if (dcls == CLASS_NONE) {
        none_steps++;
        if (none_steps >= 4) {
            motion = turn_dir;
            none_steps = 0;
        } else {
            motion = MOTION_FORWARD;
        }
        prev_worse = 0;
    } else {
        if (!prev_worse && last_was_turn)
            turn_dir = turn_dir == MOTION_LEFT ? MOTION_RIGHT : MOTION_LEFT;
        motion = turn_dir;
        length = PVM_TURN_AROUND_TICKS;
        prev_worse = 1;
        none_steps = 0;
    }
    step_end = tick + length;
    turn_around = PVM_ALGORITHM != PVM_ALG_PVM && factor == FACTOR_COGNITIVE && dcls == CLASS_WORSE;
}

/* The success counter after this tick's reading (the rule of each algorithm). */
static void count_success(uint32_t tick, int16_t reading, uint8_t differing, uint8_t best_changed,
                          uint8_t nbest_changed)
{
    if (PVM_ALGORITHM == PVM_ALG_PVM) {
        count = differing ? 1 : count + 1;
    } else if (PVM_ALGORITHM == PVM_ALG_CPVM) {
        if (best_changed)
            count = 0;
        count = reading == best ? count + 1 : 0;
    } else {
        if (nbest_changed)
            count = 0;
        if (reading == nbest)
            count++;
        else if (PVM_ALGORITHM == PVM_ALG_SCPVM || tick < PVM_CUMULATIVE_FROM)
            count = 0;
    }
}

static void declare_success(int16_t reading)
{
    succeeded = 1;
    motion = MOTION_STOP;
    apply_motion(MOTION_STOP);
    write_message(reading, 0, 1);
    set_color(COLOUR_SUCCESS);
}

/* One kilo_tick of the search. */
static void search_tick(uint32_t tick)
{
    uint16_t h_min;
    uint8_t h_join, h_yield, h_go_on, h_target;
    PVM_ATOMIC
    {
        h_min = heard_min;
        h_join = heard_join;
        h_yield = heard_yield;
        h_go_on = heard_go_on;
        h_target = heard_target;
        heard_min = 0xFFFF;
        heard_join = heard_yield = heard_go_on = heard_target = 0;
    }
    if (h_target)
        soc_tick = tick;
    if (PVM_ALGORITHM != PVM_ALG_PVM && succeeded) {
        apply_motion(MOTION_STOP);
        write_message(last_reading, 0, 1);
        set_color(COLOUR_SUCCESS);
        return;
    }
    int16_t reading = get_ambientlight();
    if (reading < 0) /* the robot was receiving: keep the last reading */
        reading = last_reading;
    uint8_t nbest_changed = 0;
    if (PVM_SOCIAL && (int32_t)h_min < (int32_t)nbest) {
        nbest = (int16_t)h_min;
        nbest_changed = 1;
    }
    last_reading = reading;
    uint8_t best_changed = 0;
    if (reading < best) {
        best = reading;
        best_changed = 1;
    }
    if (PVM_SOCIAL && reading < nbest) {
        nbest = reading;
        nbest_changed = 1;
    }
    uint8_t differing = reading != last_diff;
    uint8_t cls = CLASS_NONE;
    if (differing) {
        cls = reading < last_diff ? CLASS_BETTER : CLASS_WORSE;
        last_diff = reading;
    }
    count_success(tick, reading, differing, best_changed, nbest_changed);
    if ((!differing && count >= PVM_SUCCESS_TICKS) || h_join) {
        declare_success(reading);
        return;
    }
    if (succeeded) { /* a PVM robot whose reading changed leaves success and decides now */
        succeeded = 0;
        step_end = tick;
    }
    if (tick >= step_end)
        decide(tick, reading, cls);
    uint8_t m = motion, wait = 0;
    if (h_yield) {
        m = MOTION_STOP;
        wait = 1;
    } else if (h_go_on) {
        m = MOTION_FORWARD;
    }
    apply_motion(m);
    write_message(reading, wait, 0);
    set_color(wait ? COLOUR_COLLISION_WAIT
              : m == MOTION_FORWARD ? COLOUR_FORWARD
              : turn_around ? COLOUR_TURN_AROUND
                            : COLOUR_TURN);
}

static void setup(void)
{
    last_tick = 0xFFFFFFFF;
    last_diff = best = nbest = last_reading = prev_decision = INITIAL_READING;
    count = 0;
    step_end = 0;
    succeeded = 0;
    motion = MOTION_STOP;
    none_steps = prev_worse = turn_around = 0;
    applied_left = applied_right = 0;
    heard_min = 0xFFFF;
    heard_join = heard_yield = heard_go_on = heard_target = 0;
    soc_uid = -1;
    soc_reading = INITIAL_READING;
    soc_dist = 0;
    soc_prev = -1;
    soc_tick = 0;
    if (PVM_INITIAL_TURN == PVM_TURN_LEFT)
        turn_dir = MOTION_LEFT;
    else if (PVM_INITIAL_TURN == PVM_TURN_RIGHT)
        turn_dir = MOTION_RIGHT;
    else
        turn_dir = (rand_soft() & 1) ? MOTION_RIGHT : MOTION_LEFT;
    set_motors(0, 0);
}

static void loop(void)
{
    uint32_t now;
    PVM_ATOMIC
    {
        now = kilo_ticks;
    }
    if (now == last_tick)
        return;
    last_tick = now;
    search_tick(now);
}

int main(void)
{
    kilo_init();
    kilo_message_rx = message_rx;
    if (!PVM_UID0_ONLY || kilo_uid == 0)
        kilo_message_tx = message_tx;
    kilo_start(setup, loop);
    return 0;
}
