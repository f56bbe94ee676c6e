/* hsmc_simavr_pins: run the Arduino sketch in simavr with its real sensor path: the
 * quadrature encoders' pins driven by the plant, the motor read back from its PWM and
 * direction pins. The plant lives in the caller (Python), over stdin/stdout.
 *
 * Every INTERVAL cycles the simulation pauses and the driver prints
 *   "P <cycle> <signed high cycles> <count1> <count2> <overruns>"
 * (the last three read from the sketch's variables in SRAM) with the cycles, since the last pause, during which the PWM pin was high, counted + when the
 * direction pin was high and - when it was low (the torque's average over the interval is
 * U_FULL times that over INTERVAL); it then reads one line "n1 n2": the encoders'
 * quadrature positions (4 per line: 2 edges of A, 2 of B) at that cycle. Over the next
 * interval the driver walks each encoder's pins A and B from its position to the new one,
 * one quadrature step at a time, evenly spaced (so an edge reaches the chip at most one
 * interval after the plant crossed it). Position n has (A, B) = (0,0), (1,0), (1,1), (0,1)
 * for n mod 4 = 0..3.
 * simavr 1.6 does not drive a timer's compare-output pin, so the PWM pin's level is taken
 * from what drives it: while its compare output is connected (the COM bit in TCCR), the
 * phase-correct PWM of the Arduino core at duty OCR / 255 (its average over the interval;
 * the 490 Hz ripple itself is not modelled); otherwise the pin's PORT level (analogWrite
 * writes 0 and 255 as digitalWrite LOW and HIGH).
 * The firmware's writes to GPIOR0 (the sketch built with -DHSMC_TRACE) are printed as
 *   "M <cycle> <value>"
 * and every change of the pins' signed level (the PWM pin's mean level, signed by the
 * direction pin: the torque over U_FULL) as
 *   "W <cycle> <level>"
 * Usage: hsmc_simavr_pins ELF MCU FREQ MAX_CYCLES INTERVAL A1 B1 A2 B2 PWM DIR TCCR COM OCR
 *        ADDR_COUNT1 ADDR_COUNT2 ADDR_OVERRUNS
 * (pins as port letter and bit, e.g. E4; TCCR and OCR the data addresses of the PWM pin's
 * timer control and compare registers, COM the bit that connects its output; then the
 * data addresses of the sketch's count1, count2 (int32) and overruns (uint16)); optionally
 * N1_0 N2_0: the encoders' positions at power-up, counted from the equilibrium (the
 * encoders were zeroed there and the links then moved): the pins start there and, at the
 * pauses until the sketch's first GPIOR0 mark (the C runtime clears the counts, setup then
 * reads them), the sketch's counts are set to the x2 decoding's floor((n + 1) / 2) of the
 * pins' positions. Exit status 3 when MAX_CYCLES passed (the
 * normal end: a sketch loops forever), 4 when the firmware crashed or stopped. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <simavr/avr_ioport.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include "simavr_load.h"
#include <simavr/sim_io.h>

#define GPIOR0_ADDR 0x3E

typedef struct {
    avr_irq_t *a, *b;
    char port_a, port_b;
    int bit_a, bit_b;
    long pos, target;
    unsigned long long next_edge, spacing;
} encoder_t;

static encoder_t enc[2];
static int port_level = 0, dir_level = 0;
static double pwm_level = 0; /* the PWM pin's average level, 0..1 */
static unsigned long tccr_addr, com_bit, ocr_addr, addr_c1, addr_c2, addr_over;

static long read_i32(avr_t *avr, unsigned long a)
{
    return (long)(int32_t)((uint32_t)avr->data[a] | ((uint32_t)avr->data[a + 1] << 8) |
                           ((uint32_t)avr->data[a + 2] << 16) | ((uint32_t)avr->data[a + 3] << 24));
}
static void write_i32(avr_t *avr, unsigned long a, long v)
{
    const uint32_t u = (uint32_t)(int32_t)v;
    avr->data[a] = u & 0xFF;
    avr->data[a + 1] = (u >> 8) & 0xFF;
    avr->data[a + 2] = (u >> 16) & 0xFF;
    avr->data[a + 3] = (u >> 24) & 0xFF;
}
static unsigned long long seg_start = 0;

static avr_irq_t *pin_irq(avr_t *avr, const char *name)
{
    return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(name[0]), name[1] - '0');
}

static avr_t *the_avr;
static uint8_t ext_mask[26], ext_value[26]; /* per port letter: the pins the harness drives */

/* drive one input pin: also its "external" state, which the port keeps when the sketch's
 * INPUT_PULLUP writes the PORT bit (else the pull-up would win until the next edge) */
static void drive(avr_irq_t *irq, char port, int bit, int level)
{
    avr_ioport_external_t ext;
    const int i = port - 'A';
    ext_mask[i] |= (uint8_t)(1u << bit);
    ext_value[i] = (uint8_t)(level ? ext_value[i] | (1u << bit) : ext_value[i] & ~(1u << bit));
    ext.name = port;
    ext.mask = ext_mask[i];
    ext.value = ext_value[i];
    avr_ioctl(the_avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(port), &ext);
    avr_raise_irq(irq, level);
}

static void set_pins(encoder_t *e)
{
    static const int A[4] = {0, 1, 1, 0}, B[4] = {0, 0, 1, 1};
    const int k = (int)(((e->pos % 4) + 4) % 4);
    drive(e->a, e->port_a, e->bit_a, A[k]);
    drive(e->b, e->port_b, e->bit_b, B[k]);
}

static double high_sum = 0; /* the PWM pin's signed high time since the last pause */

/* the PWM pin's high time up to now, signed by the direction pin */
static void account(unsigned long long now)
{
    high_sum += (double)(now - seg_start) * pwm_level * (dir_level ? 1 : -1);
    seg_start = now;
}

static double said_level = 0; /* the signed level last printed as a "W" line */

/* print the pins' signed level (the PWM pin's mean level, signed by the direction pin)
 * when it changed: the cycle the torque the driver gives changed */
static void say_level(avr_t *avr)
{
    const double v = pwm_level * (dir_level ? 1 : -1);
    if (v != said_level) {
        said_level = v;
        printf("W %llu %.6f\n", (unsigned long long)avr->cycle, v);
    }
}

static double level_now(avr_t *avr)
{
    if (avr->data[tccr_addr] & (1u << com_bit)) return avr->data[ocr_addr] / 255.0;
    return port_level;
}

static void on_pwm(struct avr_irq_t *irq, uint32_t value, void *param)
{
    avr_t *avr = (avr_t *)param;
    (void)irq;
    account(avr->cycle);
    port_level = value != 0;
    pwm_level = level_now(avr);
    say_level(avr);
}

static void on_dir(struct avr_irq_t *irq, uint32_t value, void *param)
{
    avr_t *avr = (avr_t *)param;
    (void)irq;
    account(avr->cycle);
    dir_level = value != 0;
    say_level(avr);
}

static int marked = 0; /* the sketch's loop has started (its first GPIOR0 mark) */

static void on_mark(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)param;
    avr->data[addr] = v;
    marked = 1;
    printf("M %llu %u\n", (unsigned long long)avr->cycle, v);
}

int main(int argc, char **argv)
{
    avr_t *avr;
    unsigned long long max_cycles, interval, next_pause;
    int state, i;
    long n0[2] = {0, 0};
    int preset = 0;
    if (argc != 18 && argc != 20) {
        fprintf(stderr,
                "usage: %s ELF MCU FREQ MAX_CYCLES INTERVAL A1 B1 A2 B2 PWM DIR TCCR COM OCR C1 C2 OVER"
                " [N1_0 N2_0]\n",
                argv[0]);
        return 2;
    }
    avr = hsmc_load("hsmc_simavr_pins", argv[1], argv[2], argv[3]);
    if (!avr) return 2;
    max_cycles = strtoull(argv[4], NULL, 10);
    interval = strtoull(argv[5], NULL, 10);
    tccr_addr = strtoul(argv[12], NULL, 0);
    com_bit = strtoul(argv[13], NULL, 0);
    ocr_addr = strtoul(argv[14], NULL, 0);
    addr_c1 = strtoul(argv[15], NULL, 0);
    addr_c2 = strtoul(argv[16], NULL, 0);
    addr_over = strtoul(argv[17], NULL, 0);
    if (argc == 20) {
        n0[0] = strtol(argv[18], NULL, 0);
        n0[1] = strtol(argv[19], NULL, 0);
        preset = 1;
    }
    avr->log = 0;
    the_avr = avr;
    for (i = 0; i < 2; i++) {
        enc[i].a = pin_irq(avr, argv[6 + 2 * i]);
        enc[i].b = pin_irq(avr, argv[7 + 2 * i]);
        enc[i].port_a = argv[6 + 2 * i][0];
        enc[i].bit_a = argv[6 + 2 * i][1] - '0';
        enc[i].port_b = argv[7 + 2 * i][0];
        enc[i].bit_b = argv[7 + 2 * i][1] - '0';
        enc[i].pos = enc[i].target = n0[i];
        enc[i].next_edge = ~0ULL;
        set_pins(&enc[i]);
    }
    avr_irq_register_notify(pin_irq(avr, argv[10]), on_pwm, avr);
    avr_irq_register_notify(pin_irq(avr, argv[11]), on_dir, avr);
    avr_register_io_write(avr, GPIOR0_ADDR, on_mark, NULL);
    next_pause = interval;
    for (;;) {
        state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) return 4;
        if (level_now(avr) != pwm_level) { /* the compare unit was reprogrammed */
            account(avr->cycle);
            pwm_level = level_now(avr);
            say_level(avr);
        }
        for (i = 0; i < 2; i++) {
            encoder_t *e = &enc[i];
            while (e->pos != e->target && avr->cycle >= e->next_edge) {
                e->pos += e->target > e->pos ? 1 : -1;
                set_pins(e);
                e->next_edge += e->spacing;
            }
        }
        if (avr->cycle >= next_pause) {
            long n[2];
            account(avr->cycle);
            if (preset && !marked) { /* until the loop starts: the counts the pins stand at */
                for (i = 0; i < 2; i++) {
                    const long n = enc[i].pos;
                    write_i32(avr, i ? addr_c2 : addr_c1, n >= 0 ? (n + 1) / 2 : -((-n) / 2));
                }
            }
            printf("P %llu %.6f %ld %ld %u\n", (unsigned long long)avr->cycle, high_sum,
                   read_i32(avr, addr_c1), read_i32(avr, addr_c2),
                   (unsigned)(avr->data[addr_over] | (avr->data[addr_over + 1] << 8)));
            fflush(stdout);
            high_sum = 0;
            if (scanf("%ld %ld", &n[0], &n[1]) != 2) {
                fprintf(stderr, "hsmc_simavr_pins: expected 2 positions on stdin\n");
                return 2;
            }
            for (i = 0; i < 2; i++) {
                encoder_t *e = &enc[i];
                /* steps left from the last interval are taken at once: pins are never
                 * skipped, only late */
                while (e->pos != e->target) {
                    e->pos += e->target > e->pos ? 1 : -1;
                    set_pins(e);
                }
                e->target = n[i];
                if (n[i] != e->pos) {
                    const unsigned long long steps = (unsigned long long)labs(n[i] - e->pos);
                    e->spacing = interval / (steps + 1);
                    if (e->spacing == 0) e->spacing = 1;
                    e->next_edge = avr->cycle + e->spacing;
                }
            }
            next_pause += interval;
        }
        if (avr->cycle > max_cycles) {
            fflush(stdout);
            return 3;
        }
    }
}
