/* hsmc_simavr: run an AVR firmware in simavr and talk to it over stdin/stdout.
 *
 * The firmware signals events by writing a code to GPIOR0 (data address 0x3E on the
 * ATmega2560); at each one the driver prints a line with the simulated cycle count:
 *   1 "B <cycle>"              a timed call begins
 *   2 "E <cycle>"              it ends
 *   3 "R <cycle>"              the firmware reads its sensors: the driver then reads one line
 *                              "y0 y1 y2 y3" from stdin and stores it as 4 IEEE floats at the
 *                              address of hsmc_pil_y (the simulation is paused meanwhile)
 *   4 "W <cycle> <u> <code> <overruns>"   the actuator was written (hsmc_pil_u, _code, _overruns)
 *   5 "D <cycle> <overruns>"   done
 * Usage: hsmc_simavr FIRMWARE.elf MCU FREQ_HZ MAX_CYCLES ADDR_Y ADDR_U ADDR_CODE ADDR_OVERRUNS
 * (data-space addresses, from avr-nm minus 0x800000). Exit status 0 when the firmware
 * reported done, 3 when MAX_CYCLES passed first, 4 when it crashed or stopped early. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include "simavr_load.h"
#include <simavr/sim_io.h>

#define GPIOR0_ADDR 0x3E

static unsigned long addr_y, addr_u, addr_code, addr_over;
static int done = 0;

static float read_float(avr_t *avr, unsigned long a)
{
    float v;
    memcpy(&v, avr->data + a, sizeof v);
    return v;
}

static long read_int16(avr_t *avr, unsigned long a)
{
    return (int16_t)(avr->data[a] | (avr->data[a + 1] << 8));
}

static void on_event(avr_t *avr, avr_io_addr_t addr, uint8_t v, void *param)
{
    unsigned long long c = (unsigned long long)avr->cycle;
    (void)param;
    avr->data[addr] = v;
    switch (v) {
    case 1: printf("B %llu\n", c); break;
    case 2: printf("E %llu\n", c); break;
    case 3: {
        float y[4];
        printf("R %llu\n", c);
        fflush(stdout);
        if (scanf("%f %f %f %f", &y[0], &y[1], &y[2], &y[3]) != 4) {
            fprintf(stderr, "hsmc_simavr: expected 4 numbers on stdin\n");
            exit(2);
        }
        memcpy(avr->data + addr_y, y, sizeof y);
        break;
    }
    case 4:
        printf("W %llu %.9g %ld %ld\n", c, read_float(avr, addr_u), read_int16(avr, addr_code),
               read_int16(avr, addr_over) & 0xFFFF);
        break;
    case 5:
        printf("D %llu %ld\n", c, read_int16(avr, addr_over) & 0xFFFF);
        done = 1;
        break;
    default: break;
    }
    fflush(stdout);
}

int main(int argc, char **argv)
{
    avr_t *avr;
    unsigned long long max_cycles;
    int state;
    if (argc != 9) {
        fprintf(stderr, "usage: %s ELF MCU FREQ MAX_CYCLES ADDR_Y ADDR_U ADDR_CODE ADDR_OVER\n",
                argv[0]);
        return 2;
    }
    avr = hsmc_load("hsmc_simavr", argv[1], argv[2], argv[3]);
    if (!avr) return 2;
    max_cycles = strtoull(argv[4], NULL, 10);
    addr_y = strtoul(argv[5], NULL, 0);
    addr_u = strtoul(argv[6], NULL, 0);
    addr_code = strtoul(argv[7], NULL, 0);
    addr_over = strtoul(argv[8], NULL, 0);
    avr->log = 0;
    avr_register_io_write(avr, GPIOR0_ADDR, on_event, NULL);
    for (;;) {
        state = avr_run(avr);
        if (done) return 0;
        if (state == cpu_Done || state == cpu_Crashed) return 4;
        if (avr->cycle > max_cycles) return 3;
    }
}
