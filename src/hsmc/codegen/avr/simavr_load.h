/* What every simavr harness (simavr_driver.c, simavr_pins.c, simavr_imu.c) starts with: the
 * firmware ELF read, the MCU made by name, loaded, at its clock frequency [Hz]. */
#ifndef HSMC_SIMAVR_LOAD_H
#define HSMC_SIMAVR_LOAD_H
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>

/* The loaded MCU, or NULL with the reason on stderr (prefixed by the harness's name). */
static avr_t *hsmc_load(const char *tool, const char *elf, const char *mcu, const char *freq)
{
    static elf_firmware_t fw;
    avr_t *avr;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0) {
        fprintf(stderr, "%s: cannot read %s\n", tool, elf);
        return NULL;
    }
    avr = avr_make_mcu_by_name(mcu);
    if (!avr) {
        fprintf(stderr, "%s: unknown MCU %s\n", tool, mcu);
        return NULL;
    }
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = (uint32_t)strtoul(freq, NULL, 10);
    return avr;
}
#endif
