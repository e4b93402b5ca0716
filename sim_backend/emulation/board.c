/* The Kilobot board around simavr's ATmega328P: flash, EEPROM, the board's pins and ADC.
 *
 * Facts from kilolib's public source (kilolib.c, macros.h): set_motors(ccw, cw) writes
 * OCR2A / OCR2B (Timer2 PWM), the motor drivers are enabled by DDRB3 / DDRD3; set_color
 * drives the LED by six DDR bits (red D5 then D4, green C3 then C2, blue C5 then C4: the
 * low then the high bit of each 0..3 level); ADC channel 7 reads the ambient light, 6 the
 * battery. The robots sleep in power-down woken by the watchdog: simavr jumps a sleeping
 * core to its next timer event, and our sleep callback does nothing (no wall-clock wait).
 */
#include <stdlib.h>
#include <string.h>
#include "sim_avr.h"
#include "sim_irq.h"
#include "avr_adc.h"
#include "avr_eeprom.h"
#include "avr_ioport.h"

#define KB_FREQUENCY 8000000
/* The ADC's reference in millivolts: simavr converts N mV to N * 1023 / reference counts,
 * so with 1023 mV a level of N mV reads N counts. */
#define KB_REFERENCE_MV 1023
#define KB_DDRB 0x24
#define KB_DDRC 0x27
#define KB_DDRD 0x2A
#define KB_OCR2A 0xB3
#define KB_OCR2B 0xB4

typedef struct kb_board {
    avr_t *avr;
    avr_irq_t *adc;  /* the ADC's input irqs, ADC_IRQ_ADC0 first */
} kb_board;

static void kb_no_sleep(avr_t *avr, avr_cycle_count_t how_long) {
    (void)avr;
    (void)how_long;
}

kb_board *kb_new(void) {
    avr_t *avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) return NULL;
    avr->log = LOG_NONE;
    avr_init(avr);
    avr->frequency = KB_FREQUENCY;
    avr->vcc = avr->avcc = avr->aref = KB_REFERENCE_MV;
    avr->sleep = kb_no_sleep;
    avr->log = LOG_NONE;
    kb_board *board = calloc(1, sizeof *board);
    board->avr = avr;
    board->adc = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
    return board;
}

void kb_free(kb_board *board) {
    if (!board) return;
    avr_terminate(board->avr);
    free(board->avr);
    free(board);
}

/* The whole flash and EEPROM replaced, then a reset: the core starts at 0x0000. */
void kb_load(kb_board *board, const uint8_t *flash, uint32_t flash_size, const uint8_t *eeprom,
             uint32_t eeprom_size) {
    avr_t *avr = board->avr;
    uint32_t size = flash_size < avr->flashend + 1 ? flash_size : avr->flashend + 1;
    memset(avr->flash, 0xFF, avr->flashend + 1);
    memcpy(avr->flash, flash, size);
    avr->codeend = avr->flashend;
    avr_eeprom_desc_t desc = {(uint8_t *)eeprom, 0, eeprom_size};
    avr_ioctl(avr, AVR_IOCTL_EEPROM_SET, &desc);
    avr_reset(avr);
    avr->pc = 0;
    avr->state = cpu_Running;
    /* Off the charger: the charger's status line on PIND0 reads high (low while charging). */
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 0), 1);
}

void kb_read_flash(kb_board *board, uint8_t *out, uint32_t size) {
    memcpy(out, board->avr->flash, size);
}

void kb_read_eeprom(kb_board *board, uint8_t *out, uint32_t size) {
    avr_eeprom_desc_t desc = {NULL, 0, size};
    avr_ioctl(board->avr, AVR_IOCTL_EEPROM_GET, &desc);
    if (desc.ee) memcpy(out, desc.ee, size);
}

/* The EEPROMs of the ``selected`` boards into ``out`` (n, size): what their programs wrote. */
void kb_read_eeproms(kb_board **boards, int n, const uint8_t *selected, uint8_t *out,
                     uint32_t size) {
    for (int i = 0; i < n; i++)
        if (selected[i]) kb_read_eeprom(boards[i], out + (size_t)i * size, size);
}

/* ADC inputs (levels in counts 0..1023) for every board: light on 7, battery on 6. */
void kb_set_inputs(kb_board **boards, int n, const int16_t *light, const int16_t *battery) {
    for (int i = 0; i < n; i++) {
        avr_raise_irq(boards[i]->adc + ADC_IRQ_ADC7, (uint32_t)(light[i] < 0 ? 0 : light[i]));
        avr_raise_irq(boards[i]->adc + ADC_IRQ_ADC6, (uint32_t)(battery[i] < 0 ? 0 : battery[i]));
    }
}

static int kb_stopped(const avr_t *avr) {
    return avr->state == cpu_Done || avr->state == cpu_Crashed || avr->state == cpu_Stopped;
}

/* Run the ``active`` boards in lock-step to absolute cycle ``target``, ``quantum`` cycles at a
 * time: every board reaches the end of a quantum before any starts the next; the other
 * boards' clocks move to ``target``. Returns the cycles the active boards executed (for the
 * speed figure). A stopped or crashed core stays put. */
uint64_t kb_run(kb_board **boards, int n, const uint8_t *active, uint64_t target,
                uint64_t quantum) {
    uint64_t executed = 0, start = target;
    for (int i = 0; i < n; i++)
        if (active[i] && boards[i]->avr->cycle < start) start = boards[i]->avr->cycle;
    for (uint64_t edge = start; edge < target;) {
        edge = edge + quantum < target ? edge + quantum : target;
        for (int i = 0; i < n; i++) {
            if (!active[i]) continue;
            avr_t *avr = boards[i]->avr;
            uint64_t before = avr->cycle;
            while (avr->cycle < edge && !kb_stopped(avr)) avr_run(avr);
            if (kb_stopped(avr) && avr->cycle < edge) avr->cycle = edge; /* a halted core idles */
            executed += avr->cycle - before;
        }
    }
    /* The others are held: their clocks move on, nothing runs (a paused robot's time). */
    for (int i = 0; i < n; i++)
        if (!active[i] && boards[i]->avr->cycle < target) boards[i]->avr->cycle = target;
    return executed;
}

/* Move an idle board's clock to ``cycle`` without running it (a paused robot's time). */
void kb_set_cycle(kb_board *board, uint64_t cycle) {
    board->avr->cycle = cycle;
}

uint64_t kb_cycle(kb_board *board) { return board->avr->cycle; }

int kb_state(kb_board *board) { return board->avr->state; }

uint32_t kb_pc(kb_board *board) { return board->avr->pc; }

/* What the board drives: motors (n, 2: ccw, cw duties) and the LED (n, 3: r, g, b 0..3). */
void kb_outputs(kb_board **boards, int n, uint8_t *motors, uint8_t *led) {
    for (int i = 0; i < n; i++) {
        const uint8_t *d = boards[i]->avr->data;
        uint8_t ddrb = d[KB_DDRB], ddrc = d[KB_DDRC], ddrd = d[KB_DDRD];
        motors[2 * i] = (ddrb & (1 << 3)) ? d[KB_OCR2A] : 0;
        motors[2 * i + 1] = (ddrd & (1 << 3)) ? d[KB_OCR2B] : 0;
        led[3 * i] = ((ddrd >> 5) & 1) | (((ddrd >> 4) & 1) << 1);
        led[3 * i + 1] = ((ddrc >> 3) & 1) | (((ddrc >> 2) & 1) << 1);
        led[3 * i + 2] = ((ddrc >> 5) & 1) | (((ddrc >> 4) & 1) << 1);
    }
}

/* One byte of the data space (registers, I/O, SRAM), as the core sees it. */
uint8_t kb_read_data(kb_board *board, uint16_t address) {
    return address <= board->avr->ramend ? board->avr->data[address] : 0;
}

/* simavr on its own: one board run to ``cycles`` more by simavr's run loop, no quanta, no
 * board (the benchmark's floor). */
uint64_t kb_run_alone(kb_board *board, uint64_t cycles) {
    avr_t *avr = board->avr;
    uint64_t before = avr->cycle, target = avr->cycle + cycles;
    while (avr->cycle < target && !kb_stopped(avr)) avr_run(avr);
    return avr->cycle - before;
}
