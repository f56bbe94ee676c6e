/* What the test firmwares share with hsmc_simavr (simavr_driver.c): the variables the
 * driver reads and writes by their avr-nm addresses, and the GPIOR0 events it answers
 * (1, 2: a timed call's start and end; 3: read hsmc_pil_y; 4: write hsmc_pil_u; 5: done). */
#ifndef HSMC_PIL_EVENTS_H
#define HSMC_PIL_EVENTS_H
#include <avr/io.h>
#include <stdint.h>

#ifndef N_STEPS
#define N_STEPS 10
#endif

volatile float hsmc_pil_y[4];
volatile float hsmc_pil_u;
volatile int16_t hsmc_pil_code;
volatile uint16_t hsmc_pil_overruns;

#define EVENT(c) (GPIOR0 = (c))
#endif
